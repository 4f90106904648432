//! Table lookup shared by the model's maps (throttle maps, loss maps).

/// Cell index `i` (so `axis[i] <= x <= axis[i+1]`) and fraction in [0, 1]
/// for an `x` already clamped to the axis range. `hint`: the cell of the last lookup, taken when
/// `x` is still in it (`usize::MAX`: none); the result is the search's either way.
#[inline]
pub fn locate(axis: &[f64], x: f64, hint: usize) -> (usize, f64) {
    let n = axis.len();
    // the cell the search below would find: the last node ≤ x, within [0, n − 2]
    let is_cell = |h: usize| h <= n - 2 && (h == 0 || axis[h] <= x) && (h == n - 2 || x < axis[h + 1]);
    let i = if is_cell(hint) { hint } else { axis.partition_point(|&a| a <= x).saturating_sub(1).min(n - 2) };
    let t = ((x - axis[i]) / (axis[i + 1] - axis[i])).clamp(0.0, 1.0);
    (i, t)
}
