//! MATLAB Fuzzy Logic Toolbox `smf(x, [a b])`: spline-based S-shaped
//! membership function, reproduced exactly including its corner cases.

/// S-shaped membership function, identical to MATLAB `smf(x, [a b])`.
///
/// For `a < b`:
/// * `0` for `x <= a`,
/// * `2((x−a)/(b−a))²` for `a < x <= (a+b)/2`,
/// * `1 − 2((x−b)/(b−a))²` for `(a+b)/2 < x <= b`,
/// * `1` for `x >= b`.
///
/// For `a >= b` MATLAB's `smf.m` documents "SMF becomes a step function which
/// jumps from 0 to 1 at (X0+X1)/2" and computes `y = x >= (x0+x1)/2`, so the
/// step is at the midpoint and the value *at* the midpoint is 1.
///
/// A NaN `x` gives 0, as in MATLAB (its output starts as zeros and NaN falls
/// in none of the index sets).
pub fn smf(x: f64, a: f64, b: f64) -> f64 {
    let mid = 0.5 * (a + b);
    if a >= b {
        return if x >= mid { 1.0 } else { 0.0 };
    }
    if x <= a {
        0.0
    } else if x <= mid {
        let t = (x - a) / (b - a);
        2.0 * t * t
    } else if x <= b {
        let t = (x - b) / (b - a);
        1.0 - 2.0 * t * t
    } else if x > b {
        1.0
    } else {
        0.0 // NaN
    }
}

/// Largest slope of `smf(·, a, b)` (reached at the midpoint), used to bound
/// how much adjacent samples of an s-curve can differ. Infinite for a step.
pub fn smf_max_slope(a: f64, b: f64) -> f64 {
    if a >= b {
        f64::INFINITY
    } else {
        2.0 / (b - a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPS: f64 = 1e-15;

    #[test]
    fn matlab_doc_example_1_8() {
        // Hand-computed: 2*(2/7)^2 = 8/49, midpoint 0.5, 1 - 2*(2/7)^2 = 41/49.
        assert!((smf(3.0, 1.0, 8.0) - 8.0 / 49.0).abs() < EPS);
        assert!((smf(3.0, 1.0, 8.0) - 0.163_265_306_122_449).abs() < 1e-14);
        assert_eq!(smf(4.5, 1.0, 8.0), 0.5);
        assert!((smf(6.0, 1.0, 8.0) - 41.0 / 49.0).abs() < EPS);
        assert!((smf(2.0, 1.0, 8.0) - 2.0 / 49.0).abs() < EPS);
        assert!((smf(7.5, 1.0, 8.0) - (1.0 - 2.0 * (0.5f64 / 7.0).powi(2))).abs() < EPS);
    }

    #[test]
    fn saturates_outside_breakpoints() {
        assert_eq!(smf(1.0, 1.0, 8.0), 0.0);
        assert_eq!(smf(-5.0, 1.0, 8.0), 0.0);
        assert_eq!(smf(8.0, 1.0, 8.0), 1.0);
        assert_eq!(smf(100.0, 1.0, 8.0), 1.0);
        assert_eq!(smf(f64::INFINITY, 1.0, 8.0), 1.0);
        assert_eq!(smf(f64::NEG_INFINITY, 1.0, 8.0), 0.0);
    }

    #[test]
    fn nan_gives_zero_like_matlab() {
        assert_eq!(smf(f64::NAN, 1.0, 8.0), 0.0);
        assert_eq!(smf(f64::NAN, 8.0, 1.0), 0.0);
    }

    #[test]
    fn reversed_or_equal_breakpoints_step_at_midpoint() {
        // smf(x,[6 4]) in MATLAB: step at 5, value 1 at 5.
        assert_eq!(smf(4.999, 6.0, 4.0), 0.0);
        assert_eq!(smf(5.0, 6.0, 4.0), 1.0);
        assert_eq!(smf(5.5, 6.0, 4.0), 1.0);
        assert_eq!(smf(2.0, 3.0, 3.0), 0.0);
        assert_eq!(smf(3.0, 3.0, 3.0), 1.0);
    }

    #[test]
    fn continuous_and_monotone_on_fine_grid() {
        let (a, b) = (0.2, 0.9);
        let n = 10_000;
        let dx = 1.2 / n as f64;
        let bound = smf_max_slope(a, b) * dx + 1e-15;
        let mut prev = smf(-0.1, a, b);
        for i in 1..=n {
            let y = smf(-0.1 + i as f64 * dx, a, b);
            assert!(y >= prev, "not monotone at {i}");
            assert!(y - prev <= bound, "jump {} > {bound}", y - prev);
            prev = y;
        }
        assert_eq!(prev, 1.0);
    }
}
