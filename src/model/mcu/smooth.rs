//! MATLAB Curve Fitting Toolbox `smooth(y, span)` with the default
//! `'moving'` method: a centred moving average whose window shrinks
//! symmetrically at the ends, so the first and last samples are kept.
//!
//! MATLAB documents `yy(1) = y(1)`, `yy(2) = (y(1)+y(2)+y(3))/3`,
//! `yy(3) = (y(1)+…+y(5))/5`, `yy(4) = (y(2)+…+y(6))/5`, … for span 5, and
//! its `moving` helper does `span = floor(span); span = min(span, n);
//! width = span − 1 + mod(span, 2)` (even spans lose one point).

/// Turns a user span (the `SmoothSpan` parameters) into a number of points,
/// as `smooth.m` does before calling its moving average: a span `< 1` is a
/// fraction of the data length (`ceil(span·n)`), anything else is floored.
///
/// Non-positive or non-finite spans (rejected by parameter validation) map
/// to 1, i.e. no smoothing, so this never panics.
pub fn span_points(span: f64, n: usize) -> usize {
    if !span.is_finite() || span <= 0.0 {
        return 1;
    }
    let s = if span < 1.0 { (span * n as f64).ceil() } else { span.floor() };
    // The cast saturates for huge values; `smooth` clamps to `n` anyway.
    (s as usize).max(1)
}

/// Odd window width actually used for `span` points over `n` samples.
pub fn window_width(span: usize, n: usize) -> usize {
    let s = span.min(n);
    if s == 0 {
        1
    } else {
        s - 1 + s % 2
    }
}

/// Moving-average smoothing of `y` into `out`, identical to MATLAB
/// `smooth(y, span)` (method `'moving'`, no NaNs in `y`).
///
/// Sample `i` is the mean of `y[i−k ..= i+k]` with
/// `k = min(i, n−1−i, (width−1)/2)`, which is exactly MATLAB's
/// `[cbegin; filter(...); cend]` construction. Runs in O(n·width) without
/// allocating; it is only used at initialization.
///
/// # Panics
/// If `out.len() != y.len()` (a programming error, not a parameter error).
pub fn smooth(y: &[f64], span: usize, out: &mut [f64]) {
    assert_eq!(y.len(), out.len(), "smooth: output length must match input");
    let n = y.len();
    let half = (window_width(span, n) - 1) / 2;
    for (i, o) in out.iter_mut().enumerate() {
        let k = half.min(i).min(n - 1 - i);
        let window = &y[i - k..=i + k];
        *o = window.iter().sum::<f64>() / window.len() as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!((x - y).abs() < 1e-12, "index {i}: {x} != {y}");
        }
    }

    #[test]
    fn span5_matches_matlab_documentation() {
        // y = squares, hand-computed windows.
        let y = [1.0, 4.0, 9.0, 16.0, 25.0, 36.0, 49.0];
        let mut out = [0.0; 7];
        smooth(&y, 5, &mut out);
        let expect = [
            1.0,                                     // y1
            (1.0 + 4.0 + 9.0) / 3.0,                 // 14/3
            (1.0 + 4.0 + 9.0 + 16.0 + 25.0) / 5.0,   // 11
            (4.0 + 9.0 + 16.0 + 25.0 + 36.0) / 5.0,  // 18
            (9.0 + 16.0 + 25.0 + 36.0 + 49.0) / 5.0, // 27
            (36.0 + 49.0 + 25.0) / 3.0,              // 110/3
            49.0,
        ];
        close(&out, &expect);
        assert!((out[1] - 4.666_666_666_666_667).abs() < 1e-14);
    }

    #[test]
    fn even_span_is_reduced_by_one() {
        let y = [0.0, 3.0, 0.0, 6.0, 0.0, 9.0];
        let mut a = [0.0; 6];
        let mut b = [0.0; 6];
        smooth(&y, 4, &mut a);
        smooth(&y, 3, &mut b);
        assert_eq!(a, b);
        close(&b, &[0.0, 1.0, 3.0, 2.0, 5.0, 9.0]);
    }

    #[test]
    fn span_larger_than_data_is_clamped() {
        // n = 4 -> span 4 -> width 3: [y1, mean(y1..y3), mean(y2..y4), y4].
        let y = [2.0, 4.0, 8.0, 16.0];
        let mut out = [0.0; 4];
        smooth(&y, 99, &mut out);
        close(&out, &[2.0, 14.0 / 3.0, 28.0 / 3.0, 16.0]);
    }

    #[test]
    fn span_one_or_two_is_identity() {
        let y = [1.0, -2.0, 5.0];
        let mut out = [0.0; 3];
        smooth(&y, 1, &mut out);
        assert_eq!(out, y);
        smooth(&y, 2, &mut out);
        assert_eq!(out, y);
        smooth(&y, 0, &mut out);
        assert_eq!(out, y);
    }

    #[test]
    fn empty_and_single() {
        let mut out: [f64; 0] = [];
        smooth(&[], 5, &mut out);
        let mut one = [0.0];
        smooth(&[7.0], 5, &mut one);
        assert_eq!(one, [7.0]);
    }

    #[test]
    fn linear_data_is_unchanged() {
        let y: Vec<f64> = (0..20).map(|i| 0.5 * i as f64 - 3.0).collect();
        let mut out = vec![0.0; 20];
        smooth(&y, 7, &mut out);
        close(&out, &y);
    }

    #[test]
    fn span_points_follows_matlab_conventions() {
        assert_eq!(span_points(5.0, 101), 5);
        assert_eq!(span_points(5.9, 101), 5);
        assert_eq!(span_points(0.1, 101), 11); // ceil(10.1)
        assert_eq!(span_points(0.05, 100), 5);
        assert_eq!(span_points(1.0, 101), 1);
        assert_eq!(span_points(0.0, 101), 1);
        assert_eq!(span_points(f64::NAN, 101), 1);
        assert_eq!(window_width(6, 101), 5);
        assert_eq!(window_width(11, 4), 3);
    }

    #[test]
    #[should_panic(expected = "output length")]
    fn mismatched_lengths_panic() {
        let mut out = [0.0; 2];
        smooth(&[1.0, 2.0, 3.0], 3, &mut out);
    }
}
