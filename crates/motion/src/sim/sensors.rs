//! Sensor models: quantisation, noise and latency.

use std::collections::VecDeque;

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use crate::link::SensorScale;

/// Noise and latency of the position sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Standard deviation of the potentiometer noise (ADC counts).
    pub adc_noise_counts: f64,
    /// Latency of the potentiometer reading (s): the ADC reports the
    /// position this long ago (anti-alias filter and conversion).
    pub adc_latency_s: f64,
    /// Latency of the encoder count (s).
    pub encoder_latency_s: f64,
}

impl Default for SensorParams {
    /// 0.7 counts of ADC noise, 2 ms ADC latency, encoder without delay.
    fn default() -> Self {
        Self {
            adc_noise_counts: 0.7,
            adc_latency_s: 0.002,
            encoder_latency_s: 0.0,
        }
    }
}

/// A fixed delay line of samples, one per physics step.
#[derive(Debug, Clone)]
pub struct DelayLine {
    buf: VecDeque<f64>,
    len: usize,
}

impl DelayLine {
    /// A delay of `steps` physics steps, filled with `init`.
    pub fn new(steps: usize, init: f64) -> Self {
        Self {
            buf: std::iter::repeat_n(init, steps + 1).collect(),
            len: steps + 1,
        }
    }

    /// Push the newest value; returns the delayed one.
    pub fn push(&mut self, v: f64) -> f64 {
        self.buf.push_back(v);
        while self.buf.len() > self.len {
            self.buf.pop_front();
        }
        self.buf.front().copied().unwrap_or(v)
    }
}

/// The raw readings the board samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RawSensors {
    /// Joint-1 encoder count.
    pub encoder: i32,
    /// Joint-2 and joint-3 ADC counts.
    pub adc: [u16; 2],
}

/// The position sensors of the three axes.
#[derive(Debug, Clone)]
pub struct PositionSensors {
    scale: SensorScale,
    params: SensorParams,
    enc_delay: DelayLine,
    adc_delay: [DelayLine; 2],
    noise_sd: f64,
    /// Frozen reading per axis (a stuck sensor), if any.
    pub stuck: [Option<RawSensors>; 3],
    /// The latest readings.
    pub raw: RawSensors,
}

impl PositionSensors {
    /// Sensors for `scale`, at rest at screw position `screw1` (joint 1)
    /// and actuator positions `pos` (joints 2 and 3), stepped at `dt`.
    pub fn new(
        scale: SensorScale,
        params: SensorParams,
        dt: f64,
        screw1: f64,
        pos: [f64; 2],
    ) -> Self {
        let steps = |s: f64| (s / dt).round().max(0.0) as usize;
        let sd = if params.adc_noise_counts.is_finite() {
            params.adc_noise_counts.max(0.0)
        } else {
            0.0
        };
        let mut me = Self {
            scale,
            params,
            enc_delay: DelayLine::new(steps(params.encoder_latency_s), screw1),
            adc_delay: [
                DelayLine::new(steps(params.adc_latency_s), pos[0]),
                DelayLine::new(steps(params.adc_latency_s), pos[1]),
            ],
            noise_sd: sd,
            stuck: [None; 3],
            raw: RawSensors::default(),
        };
        me.raw = me.quantise(screw1, pos, None);
        me
    }

    fn quantise(&self, screw1: f64, pos: [f64; 2], rng: Option<&mut ChaCha8Rng>) -> RawSensors {
        let enc = (screw1 * self.scale.encoder_counts_per_rev).floor();
        let encoder = enc.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32;
        let max = f64::from(self.scale.adc_max());
        let mut adc = [0u16; 2];
        let mut rng = rng;
        for k in 0..2 {
            let mut c = self.scale.pot[k].to_count_f(pos[k]);
            if let Some(r) = rng.as_deref_mut() {
                let z: f64 = StandardNormal.sample(r);
                c += self.noise_sd * z;
            }
            adc[k] = c.round().clamp(0.0, max) as u16;
        }
        RawSensors { encoder, adc }
    }

    /// Sample the sensors after a physics step.
    pub fn sample(&mut self, screw1: f64, pos: [f64; 2], rng: &mut ChaCha8Rng) -> RawSensors {
        let s1 = self.enc_delay.push(screw1);
        let p = [
            self.adc_delay[0].push(pos[0]),
            self.adc_delay[1].push(pos[1]),
        ];
        let mut r = self.quantise(s1, p, Some(rng));
        if let Some(s) = self.stuck[0] {
            r.encoder = s.encoder;
        }
        for k in 0..2 {
            if let Some(s) = self.stuck[k + 1] {
                r.adc[k] = s.adc[k];
            }
        }
        // Keep the RNG stream independent of whether noise is on.
        let _: u8 = rng.gen();
        self.raw = r;
        r
    }

    /// Freeze the reading of `axis` (0-based) at its current value.
    pub fn stick(&mut self, axis: usize) {
        if axis < 3 {
            self.stuck[axis] = Some(self.raw);
        }
    }

    /// The parameters.
    pub fn params(&self) -> SensorParams {
        self.params
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn delay_line_delays_by_its_length() {
        let mut d = DelayLine::new(2, 0.0);
        assert_eq!(d.push(1.0), 0.0);
        assert_eq!(d.push(2.0), 0.0);
        assert_eq!(d.push(3.0), 1.0);
        assert_eq!(d.push(4.0), 2.0);
    }

    #[test]
    fn readings_are_quantised_noisy_and_deterministic() {
        let scale = SensorScale::default();
        let mk = || PositionSensors::new(scale, SensorParams::default(), 1e-3, 10.0, [20.0, 30.0]);
        let mut a = mk();
        let mut b = mk();
        let mut ra = ChaCha8Rng::seed_from_u64(1);
        let mut rb = ChaCha8Rng::seed_from_u64(1);
        let mut seen = std::collections::BTreeSet::new();
        for _ in 0..200 {
            let x = a.sample(10.0, [20.0, 30.0], &mut ra);
            let y = b.sample(10.0, [20.0, 30.0], &mut rb);
            assert_eq!(x, y);
            assert_eq!(x.encoder, 20000);
            let u2 = scale.u2_from_adc(x.adc[0]);
            assert!((u2 - 20.0).abs() < 5.0 * scale.pot[0].revs_per_count);
            seen.insert(x.adc[0]);
        }
        assert!(seen.len() > 1, "noise must show");
    }

    #[test]
    fn a_stuck_sensor_stays_put() {
        let scale = SensorScale::default();
        let mut s = PositionSensors::new(scale, SensorParams::default(), 1e-3, 10.0, [20.0, 30.0]);
        let mut r = ChaCha8Rng::seed_from_u64(2);
        s.sample(10.0, [20.0, 30.0], &mut r);
        s.stick(1);
        let before = s.raw.adc[0];
        for _ in 0..50 {
            s.sample(12.0, [25.0, 30.0], &mut r);
        }
        assert_eq!(s.raw.adc[0], before);
        assert_eq!(s.raw.encoder, 24000);
    }
}
