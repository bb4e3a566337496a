//! Fixed-size log-scale timing histograms: constant memory however long the run, mergeable
//! across vehicles, quantiles good to the bucket width (~4 %).

/// Number of buckets: 0.05 µs × 1.04^k covers 50 ns to beyond 10 s.
const BUCKETS: usize = 512;
const BASE_US: f64 = 0.05;
const GROWTH: f64 = 1.04;

/// A histogram of durations in microseconds.
#[derive(Debug, Clone)]
pub struct TimingHistogram {
    counts: Box<[u32; BUCKETS]>,
    total: u64,
    max_us: f64,
}

impl Default for TimingHistogram {
    fn default() -> Self {
        Self {
            counts: Box::new([0; BUCKETS]),
            total: 0,
            max_us: 0.0,
        }
    }
}

impl TimingHistogram {
    /// Records one duration \[µs\].
    pub fn record(&mut self, us: f64) {
        let k = if us <= BASE_US {
            0
        } else {
            ((us / BASE_US).ln() / GROWTH.ln()).ceil() as usize
        };
        self.counts[k.min(BUCKETS - 1)] += 1;
        self.total += 1;
        self.max_us = self.max_us.max(us);
    }

    /// Adds another histogram's counts.
    pub fn merge(&mut self, other: &Self) {
        for (a, b) in self.counts.iter_mut().zip(other.counts.iter()) {
            *a += b;
        }
        self.total += other.total;
        self.max_us = self.max_us.max(other.max_us);
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.total
    }

    /// Largest sample \[µs\].
    pub fn max_us(&self) -> f64 {
        self.max_us
    }

    /// The q-quantile (0..=1) \[µs\]: the upper edge of the bucket holding it; 0 when empty.
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.total == 0 {
            return 0.0;
        }
        let rank = ((q * self.total as f64).ceil() as u64).clamp(1, self.total);
        let mut seen = 0u64;
        for (k, c) in self.counts.iter().enumerate() {
            seen += *c as u64;
            if seen >= rank {
                return (BASE_US * GROWTH.powi(k as i32)).min(self.max_us);
            }
        }
        self.max_us
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_within_bucket_width() {
        let mut h = TimingHistogram::default();
        for i in 1..=1000 {
            h.record(i as f64);
        }
        let med = h.quantile_us(0.5);
        assert!((med - 500.0).abs() / 500.0 < 0.05, "median {med}");
        let p99 = h.quantile_us(0.99);
        assert!((p99 - 990.0).abs() / 990.0 < 0.05, "p99 {p99}");
        assert_eq!(h.max_us(), 1000.0);
        let mut g = TimingHistogram::default();
        g.merge(&h);
        assert_eq!(g.count(), 1000);
    }
}
