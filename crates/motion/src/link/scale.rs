//! Sensor scaling: raw board counts to screw revolutions (u1, u2, u3).
//!
//! Joint 1 is measured by an incremental quadrature encoder on the screw
//! (counts per screw revolution, zero at u1 = 0 once homed); joints 2 and 3
//! by potentiometers on the actuator read by a 12-bit ADC, linear:
//! `u = u_at_zero + count * revs_per_count`. The simulated board and the
//! controller both use this one type; the board reports its own scale in
//! the handshake (HELLO-ACK).

use serde::{Deserialize, Serialize};

/// Linear scale of one potentiometer channel.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PotScale {
    /// Command (screw revolutions) at ADC count 0.
    pub u_at_zero: f64,
    /// Screw revolutions per ADC count.
    pub revs_per_count: f64,
}

impl PotScale {
    /// Revolutions for a raw ADC count.
    pub fn to_revs(&self, count: u16) -> f64 {
        self.u_at_zero + f64::from(count) * self.revs_per_count
    }

    /// The (unclamped, unrounded) ADC count for a position in revolutions.
    pub fn to_count_f(&self, u: f64) -> f64 {
        (u - self.u_at_zero) / self.revs_per_count
    }
}

/// Scaling of every position sensor of the board.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorScale {
    /// Encoder counts per screw revolution of joint 1 (quadrature, x4).
    pub encoder_counts_per_rev: f64,
    /// Bits of the ADC (12 for the reference board: counts 0..=4095).
    pub adc_bits: u8,
    /// Potentiometer scale of joint 2 (index 0) and joint 3 (index 1).
    pub pot: [PotScale; 2],
    /// u1 (revolutions) of the joint-1 home switch edge: the switch is
    /// active for u1 below it.
    pub home_u1: f64,
}

impl Default for SensorScale {
    /// The reference board: a 500-line encoder (2000 counts per screw
    /// revolution), 12-bit ADC, potentiometers spanning u2 in [-2.5, 77.5]
    /// and u3 in [-2.5, 102.5] revolutions over the 4095 counts, and the
    /// home switch edge at u1 = 0.5 revolutions.
    fn default() -> Self {
        Self {
            encoder_counts_per_rev: 2000.0,
            adc_bits: 12,
            pot: [
                PotScale {
                    u_at_zero: -2.5,
                    revs_per_count: 80.0 / 4095.0,
                },
                PotScale {
                    u_at_zero: -2.5,
                    revs_per_count: 105.0 / 4095.0,
                },
            ],
            home_u1: 0.5,
        }
    }
}

impl SensorScale {
    /// The largest ADC count (4095 for 12 bits).
    pub fn adc_max(&self) -> u16 {
        ((1u32 << self.adc_bits.min(16)) - 1) as u16
    }

    /// u1 (revolutions) from an encoder count.
    pub fn u1_from_encoder(&self, count: i32) -> f64 {
        f64::from(count) / self.encoder_counts_per_rev
    }

    /// u2 (revolutions) from its ADC count.
    pub fn u2_from_adc(&self, count: u16) -> f64 {
        self.pot[0].to_revs(count)
    }

    /// u3 (revolutions) from its ADC count.
    pub fn u3_from_adc(&self, count: u16) -> f64 {
        self.pot[1].to_revs(count)
    }

    /// All three commands (u1, u2, u3) from the raw sensors of a status.
    pub fn commands(&self, encoder: i32, adc: [u16; 2]) -> [f64; 3] {
        [
            self.u1_from_encoder(encoder),
            self.u2_from_adc(adc[0]),
            self.u3_from_adc(adc[1]),
        ]
    }

    /// Resolution of each axis (revolutions per count).
    pub fn resolution(&self) -> [f64; 3] {
        [
            1.0 / self.encoder_counts_per_rev,
            self.pot[0].revs_per_count,
            self.pot[1].revs_per_count,
        ]
    }

    /// Check the scale is usable (finite, positive resolutions, 8..=16 bits).
    pub fn validate(&self) -> Result<(), String> {
        if !(self.encoder_counts_per_rev.is_finite() && self.encoder_counts_per_rev > 0.0) {
            return Err(format!(
                "encoder_counts_per_rev must be > 0, got {}",
                self.encoder_counts_per_rev
            ));
        }
        if !(8..=16).contains(&self.adc_bits) {
            return Err(format!("adc_bits must be 8..=16, got {}", self.adc_bits));
        }
        for (i, p) in self.pot.iter().enumerate() {
            if !(p.u_at_zero.is_finite() && p.revs_per_count.is_finite() && p.revs_per_count > 0.0)
            {
                return Err(format!(
                    "pot[{i}] (joint {}): u_at_zero must be finite and revs_per_count > 0",
                    i + 2
                ));
            }
        }
        if !self.home_u1.is_finite() {
            return Err("home_u1 must be finite".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_scale_is_valid_and_maps_the_box() {
        let s = SensorScale::default();
        s.validate().unwrap();
        assert_eq!(s.adc_max(), 4095);
        // The whole nominal box lies inside the pots' span.
        assert!(s.pot[0].to_count_f(0.0) > 0.0 && s.pot[0].to_count_f(75.25) < 4095.0);
        assert!(s.pot[1].to_count_f(0.0) > 0.0 && s.pot[1].to_count_f(100.0) < 4095.0);
        assert!((s.u1_from_encoder(2000) - 1.0).abs() < 1e-12);
        let c = s.pot[0].to_count_f(10.0).round() as u16;
        assert!((s.u2_from_adc(c) - 10.0).abs() <= s.pot[0].revs_per_count);
    }

    #[test]
    fn bad_scale_is_refused() {
        let s = SensorScale {
            encoder_counts_per_rev: 0.0,
            ..SensorScale::default()
        };
        assert!(s.validate().unwrap_err().contains("encoder"));
    }
}
