//! Holding a fixed loop rate on the host clock, and measuring how well it
//! is held (period jitter).

use std::time::{Duration, Instant};

/// How many recent periods the jitter statistics look at.
const WINDOW: usize = 4096;
/// The last stretch of each wait is spun rather than slept, for accuracy.
const SPIN: Duration = Duration::from_micros(250);

/// Paces a loop at a fixed period and records the periods it achieved.
#[derive(Debug, Clone)]
pub struct Pacer {
    period: Duration,
    next: Option<Instant>,
    last_start: Option<Instant>,
    /// Recent |period - nominal| (ms), a ring.
    jitter: Vec<f64>,
    at: usize,
    samples: u64,
    sum_ms: f64,
    max_jitter_ms: f64,
    p99_cache: f64,
}

impl Pacer {
    /// A pacer for `period`.
    pub fn new(period: Duration) -> Self {
        Self {
            period,
            next: None,
            last_start: None,
            jitter: Vec::with_capacity(WINDOW),
            at: 0,
            samples: 0,
            sum_ms: 0.0,
            max_jitter_ms: 0.0,
            p99_cache: 0.0,
        }
    }

    /// Wait for the start of the next cycle. Returns `true` when the
    /// deadline was already more than one period past (a missed cycle);
    /// the schedule then restarts from now.
    pub fn wait(&mut self) -> bool {
        let now = Instant::now();
        let next = *self.next.get_or_insert(now);
        let mut missed = false;
        if now < next {
            let left = next - now;
            if left > SPIN {
                std::thread::sleep(left - SPIN);
            }
            while Instant::now() < next {
                std::hint::spin_loop();
            }
        } else if now - next > self.period {
            missed = true;
        }
        let start = Instant::now();
        if let Some(prev) = self.last_start {
            let p_ms = (start - prev).as_secs_f64() * 1e3;
            let j = (p_ms - self.period.as_secs_f64() * 1e3).abs();
            if self.jitter.len() < WINDOW {
                self.jitter.push(j);
            } else {
                self.jitter[self.at] = j;
            }
            self.at = (self.at + 1) % WINDOW;
            self.samples += 1;
            self.sum_ms += p_ms;
            self.max_jitter_ms = self.max_jitter_ms.max(j);
            if self.samples.is_multiple_of(256) {
                self.p99_cache = self.jitter_quantile_ms(0.99);
            }
        }
        self.last_start = Some(start);
        self.next = Some(if missed { start } else { next } + self.period);
        missed
    }

    /// Periods measured.
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// Mean period (ms).
    pub fn mean_period_ms(&self) -> f64 {
        if self.samples == 0 {
            0.0
        } else {
            self.sum_ms / self.samples as f64
        }
    }

    /// Largest |period - nominal| (ms) since the start.
    pub fn max_jitter_ms(&self) -> f64 {
        self.max_jitter_ms
    }

    /// The 99th percentile of |period - nominal| (ms), recomputed every
    /// 256 periods (cheap to read every cycle).
    pub fn jitter_p99_ms(&self) -> f64 {
        self.p99_cache
    }

    /// A quantile (0..1) of |period - nominal| over the recent window (ms).
    pub fn jitter_quantile_ms(&self, q: f64) -> f64 {
        if self.jitter.is_empty() {
            return 0.0;
        }
        let mut v = self.jitter.clone();
        v.sort_by(f64::total_cmp);
        let i = ((v.len() - 1) as f64 * q.clamp(0.0, 1.0)).round() as usize;
        v[i]
    }

    /// The recent |period - nominal| values (ms), oldest first is not guaranteed.
    pub fn recent_jitter_ms(&self) -> &[f64] {
        &self.jitter
    }
}
