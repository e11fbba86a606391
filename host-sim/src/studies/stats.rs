//! Small statistics of (x, y) curves used by the studies' verdicts.

use crate::batch::PointResult;

/// A curve "grows with x" when its correlation with x exceeds this (Figs. 11, 12, 16).
pub const MIN_TREND_CORRELATION: f64 = 0.5;

/// Pearson correlation of x and y (NaN below three points).
pub fn correlation(p: &[(f64, f64)]) -> f64 {
    let n = p.len() as f64;
    if p.len() < 3 {
        return f64::NAN;
    }
    let (mx, my) = p
        .iter()
        .fold((0.0, 0.0), |(a, b), q| (a + q.0 / n, b + q.1 / n));
    let (mut sxy, mut sxx, mut syy) = (0.0, 0.0, 0.0);
    for (x, y) in p {
        sxy += (x - mx) * (y - my);
        sxx += (x - mx) * (x - mx);
        syy += (y - my) * (y - my);
    }
    sxy / (sxx * syy).sqrt()
}

/// Largest y (NaN when empty).
pub fn max_y(p: &[(f64, f64)]) -> f64 {
    p.iter().map(|q| q.1).fold(f64::NAN, f64::max)
}

/// Smallest y (+∞ when empty).
pub fn min_y(p: &[(f64, f64)]) -> f64 {
    p.iter().map(|q| q.1).fold(f64::INFINITY, f64::min)
}

/// y at abscissa `x` (within 1e-9), NaN if absent.
pub fn y_at(p: &[(f64, f64)], x: f64) -> f64 {
    p.iter()
        .find(|q| (q.0 - x).abs() < 1e-9)
        .map(|q| q.1)
        .unwrap_or(f64::NAN)
}

/// Mean (NaN when empty).
pub fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// y_a / y_b at the abscissas of `a` where `b` has a positive value.
pub fn ratios(a: &[(f64, f64)], b: &[(f64, f64)]) -> Vec<(f64, f64)> {
    a.iter()
        .filter_map(|(x, ya)| {
            let yb = y_at(b, *x);
            (yb > 0.0).then(|| (*x, ya / yb))
        })
        .collect()
}

/// How many of `runs` reached contact.
pub fn contacts<'a>(runs: impl IntoIterator<Item = &'a PointResult>) -> usize {
    runs.into_iter().filter(|p| p.metrics.contact()).count()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn correlation_of_lines() {
        let up: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, 2.0 * i as f64 + 1.0)).collect();
        assert!((correlation(&up) - 1.0).abs() < 1e-12);
        let down: Vec<(f64, f64)> = (0..10).map(|i| (i as f64, -(i as f64))).collect();
        assert!((correlation(&down) + 1.0).abs() < 1e-12);
        assert!(correlation(&up[..2]).is_nan());
    }

    #[test]
    fn ratios_skip_missing_and_zero() {
        let a = [(1.0, 2.0), (2.0, 3.0), (3.0, 4.0)];
        let b = [(1.0, 1.0), (3.0, 0.0)];
        assert_eq!(ratios(&a, &b), vec![(1.0, 2.0)]);
        assert_eq!(y_at(&a, 2.0), 3.0);
        assert!(y_at(&a, 5.0).is_nan());
        assert_eq!(max_y(&a), 4.0);
        assert_eq!(min_y(&a), 2.0);
        assert!(mean(&[]).is_nan());
    }
}
