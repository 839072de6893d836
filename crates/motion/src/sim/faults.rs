//! Link fault injection: dropped, corrupted and delayed frames.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// What goes wrong on the wire (applied per frame, both directions).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct LinkFaults {
    /// Probability that a frame is dropped.
    pub drop_rate: f64,
    /// Probability that a frame has one random bit flipped.
    pub corrupt_rate: f64,
    /// Extra one-way delay of every board reply (ms).
    pub delay_ms: f64,
    /// Close the connection this long after it opened (s); once per connection.
    pub disconnect_after_s: Option<f64>,
}

impl LinkFaults {
    /// Check the rates are probabilities and the delays non-negative.
    pub fn validate(&self) -> Result<(), String> {
        for (f, p) in [
            ("drop_rate", self.drop_rate),
            ("corrupt_rate", self.corrupt_rate),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{f} must be a probability in [0, 1], got {p}"));
            }
        }
        if !(self.delay_ms.is_finite() && self.delay_ms >= 0.0) {
            return Err(format!("delay_ms must be >= 0, got {}", self.delay_ms));
        }
        if let Some(s) = self.disconnect_after_s {
            if !(s.is_finite() && s >= 0.0) {
                return Err(format!("disconnect_after_s must be >= 0, got {s}"));
            }
        }
        Ok(())
    }
}

/// Counts of what the injector did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct InjectorStats {
    /// Frames passed through.
    pub frames: u64,
    /// Frames dropped.
    pub dropped: u64,
    /// Frames corrupted.
    pub corrupted: u64,
}

/// Applies [`LinkFaults`] to encoded frames, from a seeded RNG.
#[derive(Debug, Clone)]
pub struct FaultInjector {
    faults: LinkFaults,
    rng: ChaCha8Rng,
    /// What it did.
    pub stats: InjectorStats,
}

impl FaultInjector {
    /// An injector with its own seed.
    pub fn new(faults: LinkFaults, seed: u64) -> Self {
        Self {
            faults,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x11E4_F00D),
            stats: InjectorStats::default(),
        }
    }

    /// The faults applied.
    pub fn faults(&self) -> LinkFaults {
        self.faults
    }

    /// Pass one encoded frame (delimiter included): `None` when dropped,
    /// else the frame, possibly with one bit flipped.
    pub fn apply(&mut self, mut frame: Vec<u8>) -> Option<Vec<u8>> {
        self.stats.frames += 1;
        if self.faults.drop_rate > 0.0 && self.rng.gen_bool(self.faults.drop_rate) {
            self.stats.dropped += 1;
            return None;
        }
        if self.faults.corrupt_rate > 0.0
            && self.rng.gen_bool(self.faults.corrupt_rate)
            && frame.len() > 1
        {
            // Any byte but the final delimiter (a flipped delimiter would
            // only merge this frame with the next one).
            let i = self.rng.gen_range(0..frame.len() - 1);
            let bit = self.rng.gen_range(0..8);
            frame[i] ^= 1 << bit;
            self.stats.corrupted += 1;
        }
        Some(frame)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_are_roughly_honoured_and_deterministic() {
        let f = LinkFaults {
            drop_rate: 0.1,
            corrupt_rate: 0.1,
            ..LinkFaults::default()
        };
        let mut a = FaultInjector::new(f, 3);
        let mut b = FaultInjector::new(f, 3);
        for _ in 0..10_000 {
            assert_eq!(a.apply(vec![1, 2, 3, 0]), b.apply(vec![1, 2, 3, 0]));
        }
        assert!((800..1200).contains(&a.stats.dropped), "{:?}", a.stats);
        assert!((700..1100).contains(&a.stats.corrupted), "{:?}", a.stats);
    }

    #[test]
    fn bad_rates_are_refused() {
        let f = LinkFaults {
            drop_rate: 1.5,
            ..LinkFaults::default()
        };
        assert!(f.validate().unwrap_err().contains("drop_rate"));
    }
}
