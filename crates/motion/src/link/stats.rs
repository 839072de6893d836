//! Link health counters, kept by every transport and read by callers.

use serde::Serialize;

/// Health of a link since it was opened (counters survive reconnects).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct LinkStats {
    /// Frames sent to the board.
    pub frames_sent: u64,
    /// Valid frames received from the board.
    pub frames_received: u64,
    /// Frames rejected for a CRC mismatch.
    pub crc_errors: u64,
    /// Frames rejected for bad framing or payload (COBS, length, type).
    pub decode_errors: u64,
    /// Cycles where the status answering this cycle's command did not arrive in time.
    pub timeouts: u64,
    /// Board status frames missing from the board's sequence (gaps counted in frames).
    pub seq_gaps: u64,
    /// Cycles that got no status at all (neither fresh nor late), plus
    /// cycles the caller reported as overrun ([`super::HardwareLink::note_missed_cycle`]).
    pub missed_cycles: u64,
    /// Status frames that answered an older command than the one just sent.
    pub late_replies: u64,
    /// Successful handshakes (1 after connect, +1 per reconnect).
    pub sessions: u64,
    /// Round-trip latency of the last matched reply (microseconds).
    pub latency_last_us: f64,
    /// Mean round-trip latency of matched replies (microseconds).
    pub latency_mean_us: f64,
    /// Largest round-trip latency of a matched reply (microseconds).
    pub latency_max_us: f64,
    /// Matched replies behind the latency figures.
    pub latency_samples: u64,
}

impl LinkStats {
    /// Record one round-trip latency (microseconds).
    pub fn record_latency(&mut self, us: f64) {
        self.latency_last_us = us;
        self.latency_samples += 1;
        self.latency_mean_us += (us - self.latency_mean_us) / self.latency_samples as f64;
        if us > self.latency_max_us {
            self.latency_max_us = us;
        }
    }

    /// Account for a received board sequence number, given the previous one.
    pub fn record_board_seq(&mut self, prev: Option<u32>, seq: u32) {
        if let Some(p) = prev {
            let gap = seq.wrapping_sub(p);
            if gap > 1 && gap < u32::MAX / 2 {
                self.seq_gaps += u64::from(gap - 1);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn latency_mean_and_max() {
        let mut s = LinkStats::default();
        for v in [100.0, 300.0, 200.0] {
            s.record_latency(v);
        }
        assert_eq!(s.latency_last_us, 200.0);
        assert!((s.latency_mean_us - 200.0).abs() < 1e-9);
        assert_eq!(s.latency_max_us, 300.0);
    }

    #[test]
    fn seq_gaps_count_missing_frames_across_wrap() {
        let mut s = LinkStats::default();
        s.record_board_seq(Some(u32::MAX - 1), 1); // MAX, 0 missing
        assert_eq!(s.seq_gaps, 2);
        s.record_board_seq(Some(5), 6);
        s.record_board_seq(None, 9);
        assert_eq!(s.seq_gaps, 2);
    }
}
