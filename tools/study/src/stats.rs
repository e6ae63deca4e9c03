//! The study's statistics: rates, means, the one percentile function, and the solve-time
//! statistics built on it.

use serde::{Deserialize, Serialize};

/// The `p`-quantile (0 ≤ p ≤ 1) of ascending `sorted` values, interpolated linearly between
/// the elements of rank ⌊h⌋ and ⌈h⌉, h = (n − 1)·p (numpy's default, so that the median of an
/// even count is the mean of the middle two); None when there are none.
pub fn percentile(sorted: &[f64], p: f64) -> Option<f64> {
    let last = sorted.len().checked_sub(1)?;
    let h = last as f64 * p.clamp(0.0, 1.0);
    let (lo, hi) = (h.floor() as usize, (h.ceil() as usize).min(last));
    let (a, b) = (sorted[lo], sorted[hi]);
    Some(if lo == hi { a } else { a + (h - lo as f64) * (b - a) })
}

/// `k` of `n` in percent (0 when `n` is 0).
pub fn percent(k: usize, n: usize) -> f64 {
    100.0 * k as f64 / n.max(1) as f64
}

/// The 95 % Wilson score interval of `k` successes in `n` trials, in percent ([0, 100] when
/// `n` is 0: no information).
pub fn wilson95(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 100.0];
    }
    const Z: f64 = 1.959_963_984_540_054; // the 97.5 % quantile of the normal distribution
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z * Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / (1.0 + z2 / n);
    // at k = 0 (k = n) the lower (upper) end is exactly 0 (1): centre ∓ half cancel only up to rounding
    let lo = if k == 0.0 { 0.0 } else { (centre - half).max(0.0) };
    let hi = if p == 1.0 { 1.0 } else { (centre + half).min(1.0) };
    [100.0 * lo, 100.0 * hi]
}

/// The mean of `n` values given as an iterator (0 when `n` is 0).
pub fn mean(values: impl Iterator<Item = f64>, n: usize) -> f64 {
    values.sum::<f64>() / n.max(1) as f64
}

/// `values` sorted ascending (NaN last).
pub fn sorted(mut values: Vec<f64>) -> Vec<f64> {
    values.sort_by(|a, b| a.total_cmp(b));
    values
}

/// Per-step solve times: how many steps, median, p99 and maximum (ms).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SolveTimes {
    pub steps: usize,
    pub median_ms: f64,
    pub p99_ms: f64,
    pub max_ms: f64,
}

impl SolveTimes {
    /// The statistics of solve times in seconds; None without any step (a run that ends at
    /// t = 0 has no control step, and no statistic is a number then).
    pub fn of(times_s: impl IntoIterator<Item = f64>) -> Option<SolveTimes> {
        let t = sorted(times_s.into_iter().collect());
        let ms = |p: f64| percentile(&t, p).map(|s| s * 1e3);
        Some(SolveTimes {
            steps: t.len(),
            median_ms: ms(0.5)?,
            p99_ms: ms(0.99)?,
            max_ms: ms(1.0)?,
        })
    }

    /// "median 0.416 ms, p99 1.368 ms, max 1.368 ms".
    pub fn summary(&self) -> String {
        format!(
            "median {:.3} ms, p99 {:.3} ms, max {:.3} ms",
            self.median_ms, self.p99_ms, self.max_ms
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolated_percentiles_and_no_statistic_without_steps() {
        let t = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(percentile(&t, 0.5), Some(2.5)); // the middle two's mean, as numpy's median
        assert_eq!(percentile(&t, 0.25), Some(1.75)); // numpy.percentile(t, 25)
        assert_eq!(percentile(&t, 0.0), Some(1.0));
        assert_eq!(percentile(&t, 1.0), Some(4.0));
        assert_eq!(percentile(&[], 0.5), None);
        let s = SolveTimes::of([0.003, 0.001, 0.002]).expect("steps");
        assert_eq!((s.steps, s.median_ms, s.max_ms), (3, 2.0, 3.0));
        assert_eq!(SolveTimes::of([]), None);
    }

    /// Wilson's interval against the closed form evaluated independently: 78 of 192 is
    /// 40.62 % in [33.93, 47.69] %.
    #[test]
    fn wilson_intervals() {
        let [lo, hi] = wilson95(78, 192);
        assert!((lo - 33.9279).abs() < 1e-3 && (hi - 47.6899).abs() < 1e-3, "{lo} {hi}");
        let [lo, hi] = wilson95(0, 10);
        assert!(lo == 0.0 && (hi - 27.7533).abs() < 1e-3, "{hi}");
        let [lo, hi] = wilson95(10, 10);
        assert!((lo - 72.2467).abs() < 1e-3 && (hi - 100.0).abs() < 1e-9, "{lo} {hi}");
        assert_eq!(wilson95(0, 0), [0.0, 100.0]);
        assert_eq!(wilson95(0, 192)[0], 0.0);
        assert_eq!(wilson95(192, 192)[1], 100.0);
    }
}
