//! Statistics over seeds: mean ± sample std, and curves aggregated on a
//! common step grid.

use super::load::RunData;

/// Mean, sample std (n − 1) and count.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stat {
    /// Mean.
    pub mean: f64,
    /// Sample standard deviation (0 for one value).
    pub std: f64,
    /// Number of values.
    pub n: usize,
}

/// Mean ± sample std of `xs` (None when empty).
pub fn mean_std(xs: &[f64]) -> Option<Stat> {
    if xs.is_empty() {
        return None;
    }
    let n = xs.len();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let std = if n > 1 {
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
    } else {
        0.0
    };
    Some(Stat { mean, std, n })
}

/// One point of an aggregated curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Env steps.
    pub x: f64,
    /// Mean over seeds.
    pub mean: f64,
    /// Std over seeds.
    pub std: f64,
    /// Seeds.
    pub n: usize,
}

pub(super) fn interp(s: &[(f64, f64)], x: f64) -> Option<f64> {
    let first = s.first()?;
    let last = s.last()?;
    if x < first.0 - 1e-9 || x > last.0 + 1e-9 {
        return None;
    }
    for w in s.windows(2) {
        let (a, b) = (w[0], w[1]);
        if x <= b.0 {
            if b.0 - a.0 <= 0.0 {
                return Some(b.1);
            }
            let t = ((x - a.0) / (b.0 - a.0)).clamp(0.0, 1.0);
            return Some(a.1 + t * (b.1 - a.1));
        }
    }
    Some(last.1)
}

/// Mean ± std over runs of `key` against the metric `x`. When every run has
/// the same x values they are used as they are; otherwise each run is
/// linearly interpolated on 100 evenly spaced points over the range every
/// run covers.
pub fn aggregate_curve_against(
    runs: &[&RunData],
    x: &str,
    key: &str,
    scale: f64,
) -> Vec<CurvePoint> {
    let series: Vec<Vec<(f64, f64)>> = runs
        .iter()
        .map(|r| r.series_against(x, key))
        .filter(|s| !s.is_empty())
        .collect();
    if series.is_empty() {
        return Vec::new();
    }
    let xs0: Vec<f64> = series[0].iter().map(|p| p.0).collect();
    let aligned = series
        .iter()
        .all(|s| s.len() == xs0.len() && s.iter().zip(&xs0).all(|(p, x)| p.0 == *x));
    let grid: Vec<f64> = if aligned {
        xs0
    } else {
        let lo = series.iter().map(|s| s[0].0).fold(f64::MIN, f64::max);
        let hi = series
            .iter()
            .map(|s| s[s.len() - 1].0)
            .fold(f64::MAX, f64::min);
        if hi < lo {
            return Vec::new();
        }
        (0..100).map(|i| lo + (hi - lo) * i as f64 / 99.0).collect()
    };
    grid.iter()
        .filter_map(|&x| {
            let ys: Vec<f64> = series
                .iter()
                .filter_map(|s| interp(s, x))
                .map(|y| y * scale)
                .collect();
            mean_std(&ys).map(|st| CurvePoint {
                x,
                mean: st.mean,
                std: st.std,
                n: st.n,
            })
        })
        .collect()
}
