//! The distribution of point errors over a log, in memory bounded by its resolution, not by the log's
//! length: a histogram of logarithmic bins, 4096 per octave. A value x falls in bin ⌊4096 log₂ x⌋, whose
//! geometric middle 2^((b + ½)/4096) stands for it, so that every quantile is the true one within a factor
//! 2^(1/8192) (0.0085 %) — under 0.05 mm for errors under 60 cm, half the 0.1 mm the report prints. The
//! mean is exact.

use std::collections::BTreeMap;

/// Bins per doubling of the value.
const BINS_PER_OCTAVE: f64 = 4096.0;

/// Point errors \[m\] of a log, as a histogram fine enough for quantiles within 0.0085 % and an exact
/// mean.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ErrorDistribution {
    /// Bin → values in it; `i32::MIN` holds the zeros.
    bins: BTreeMap<i32, u64>,
    count: u64,
    sum: f64,
}

impl ErrorDistribution {
    /// Adds `error` (a distance, ≥ 0; anything not positive counts as 0).
    pub fn push(&mut self, error: f64) {
        let bin = if error > 0.0 {
            // Saturating: an error of 2^±(2³¹/1024) m is not a distance.
            (error.log2() * BINS_PER_OCTAVE).floor() as i32
        } else {
            i32::MIN
        };
        *self.bins.entry(bin).or_default() += 1;
        self.count += 1;
        self.sum += error.max(0.0);
    }

    /// How many errors were added.
    pub fn len(&self) -> usize {
        self.count as usize
    }

    /// No error was added.
    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// The mean (NaN when empty).
    pub fn mean(&self) -> f64 {
        self.sum / self.count as f64
    }

    /// The `p` quantile by nearest rank: the value of rank round((count − 1)·p) of the sorted values, within
    /// the bin resolution (NaN when empty).
    pub fn quantile(&self, p: f64) -> f64 {
        let last = self.count.saturating_sub(1);
        let rank = (last as f64 * p.clamp(0.0, 1.0)).round() as u64;
        let mut below = 0;
        for (&bin, &count) in &self.bins {
            below += count;
            if rank < below {
                return match bin {
                    i32::MIN => 0.0,
                    bin => ((f64::from(bin) + 0.5) / BINS_PER_OCTAVE).exp2(),
                };
            }
        }
        f64::NAN
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_match_the_sorted_values_within_the_bin_resolution() {
        let mut values: Vec<f64> = (1..=5000u64)
            .map(|i| ((i * 7919) % 5003) as f64 * 1e-4)
            .collect();
        values.push(0.0);
        let mut distribution = ErrorDistribution::default();
        values.iter().for_each(|&v| distribution.push(v));
        values.sort_by(f64::total_cmp);
        assert_eq!(distribution.len(), values.len());
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        assert!((distribution.mean() - mean).abs() < 1e-12 * mean);
        for p in [0.0, 0.1, 0.5, 0.9, 0.99, 1.0] {
            let exact = values[((values.len() - 1) as f64 * p).round() as usize];
            let binned = distribution.quantile(p);
            assert!(
                (binned - exact).abs() <= 8.5e-5 * exact,
                "p {p}: {binned} for {exact}"
            );
        }
        assert_eq!(distribution.quantile(0.0), 0.0);
        assert!(ErrorDistribution::default().quantile(0.5).is_nan());
        // Memory: the occupied bins, not the values.
        assert!(distribution.bins.len() <= 5001);
    }
}
