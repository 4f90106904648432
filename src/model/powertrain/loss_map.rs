//! Motor and inverter losses (beyond the report, which models lossless motors; report section 7
//! asks for driveline power losses): a table of the loss over torque × speed, both quadrants,
//! normalized to the motor so that one table serves any size of the same machine type.
//!
//! Axes: torque as a share of `T_max_EM` in [−1, 1] (negative = generating, relative to the
//! direction of rotation), speed as a share of `w_max_EM` in [0, 1]; values: the loss as a share
//! of `P_max_EM`. So `P_loss(T, ω) = P_max_EM · L(T·sign(ω)/T_max_EM, |ω|/w_max_EM)`, bilinear
//! between the nodes and held at the edges. The electrical power of the motor is then
//! `T·ω + P_loss` in both quadrants: a motoring motor draws more than it delivers, a generating
//! one returns less than it takes in. An empty map is lossless (the report).

use super::motor::MotorParams;
use crate::model::interp::locate;
use crate::model::snapshot::{Reader, Writer};

/// The most nodes per axis (bounds the memory of a map and of the FMU state).
pub const MAX_NODES: usize = 64;

/// A motor's size as the map's lookups use it: `P_max_EM`, `T_max_EM` and the reciprocals of
/// `T_max_EM` and `w_max_EM`, made from the motor's (tunable) parameters when they change.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LossScale {
    /// W
    pub p_max: f64,
    /// N m
    pub t_max: f64,
    inv_t_max: f64,
    inv_w_max: f64,
    w_max: f64,
    /// T_max_EM and w_max_EM > 0 (else the map gives no loss)
    valid: bool,
}

impl LossScale {
    /// Whether this is the scale of `m` (compares the sizes; no division).
    pub fn is_of(&self, m: &MotorParams) -> bool {
        self.p_max == m.p_max && self.t_max == m.t_max && self.w_max == m.w_max
    }

    pub fn of(m: &MotorParams) -> Self {
        LossScale {
            p_max: m.p_max,
            t_max: m.t_max,
            inv_t_max: 1.0 / m.t_max,
            inv_w_max: 1.0 / m.w_max,
            w_max: m.w_max,
            valid: m.t_max > 0.0 && m.w_max > 0.0,
        }
    }
}

/// A normalized loss table; empty = lossless.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LossMap {
    /// torque nodes, shares of `T_max_EM`, ascending
    torque: Vec<f64>,
    /// speed nodes, shares of `w_max_EM`, ascending from 0
    speed: Vec<f64>,
    /// `loss[j * speed.len() + i]` at torque node j, speed node i, shares of `P_max_EM`
    loss: Vec<f64>,
    /// the cell each axis's lookup tries first
    torque_guess: Guess,
    speed_guess: Guess,
    /// the largest value of `loss`
    max_share: f64,
    /// both axes evenly spaced (the lookups take the short path)
    even: bool,
    /// per cell (j, i) at `j * (speed.len() − 1) + i`: its corners' values
    /// [(j, i), (j, i + 1), (j + 1, i), (j + 1, i + 1)], so a lookup reads one entry
    cells: Vec<[f64; 4]>,
}

/// A speed's cell on the speed axis and whether the rotor turns backward.
struct AtSpeed {
    cell: usize,
    frac: f64,
    backward: bool,
}

/// How an axis finds the cell of a value. An evenly spaced axis (the shipped map; nodes within
/// 1e-9 of the range of even) computes it from the position on the axis; any other takes that as
/// a first guess, checked, and searches when it is wrong.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Guess {
    first: f64,
    /// 1 / mean spacing
    inv_step: f64,
    last_cell: usize,
    /// the last node's position, `last_cell + 1`
    last_pos: f64,
    even: bool,
}

impl Guess {
    fn of(axis: &[f64]) -> Self {
        let n = axis.len();
        let (first, range) = (axis[0], axis[n - 1] - axis[0]);
        let step = range / (n - 1) as f64;
        let even = axis.iter().enumerate().all(|(k, x)| (x - (first + k as f64 * step)).abs() <= 1e-9 * range);
        Guess { first, inv_step: 1.0 / step, last_cell: n - 2, last_pos: (n - 1) as f64, even }
    }

    /// The cell of `x` (finite; clamped to the axis) and the fraction in it. `EVEN`: the caller
    /// knows the axis is evenly spaced.
    #[inline(always)]
    fn locate<const EVEN: bool>(&self, axis: &[f64], x: f64) -> (usize, f64) {
        if EVEN || self.even {
            let p = (x - self.first) * self.inv_step;
            // `clamp(0.0, last_pos)` for the finite p, without its check of the bounds' order
            let pos = if p < 0.0 {
                0.0
            } else if p > self.last_pos {
                self.last_pos
            } else {
                p
            };
            // i64 converts in one instruction each way; pos is in [0, 63]
            let i = (pos as i64).min(self.last_cell as i64);
            return (i as usize, pos - i as f64);
        }
        self.locate_uneven(axis, x)
    }

    /// [`Guess::locate`] on an unevenly spaced axis: the guess checked, a search when it is wrong.
    // out of line, so the even axes' lookups keep no registers for it
    #[inline(never)]
    fn locate_uneven(&self, axis: &[f64], x: f64) -> (usize, f64) {
        let x = x.clamp(axis[0], axis[axis.len() - 1]);
        // float → usize saturates, so this is always a valid cell
        let guess = (((x - self.first) * self.inv_step) as usize).min(self.last_cell);
        locate(axis, x, guess)
    }
}

fn check_axis(name: &str, x: &[f64], lo: f64, hi: f64) -> Result<(), String> {
    if x.len() < 2 || x.len() > MAX_NODES {
        return Err(format!("{name} must have 2 to {MAX_NODES} nodes, has {}", x.len()));
    }
    if x.iter().any(|v| !v.is_finite() || *v < lo || *v > hi) {
        return Err(format!("{name} nodes must be in [{lo}, {hi}]"));
    }
    if x.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!("{name} nodes must rise strictly"));
    }
    Ok(())
}

impl LossMap {
    /// A map from its nodes; `loss` row by row (one row per torque node). Errors name what is
    /// wrong.
    pub fn new(torque: Vec<f64>, speed: Vec<f64>, loss: Vec<f64>) -> Result<Self, String> {
        check_axis("torque", &torque, -1.0, 1.0)?;
        check_axis("speed", &speed, 0.0, 1.0)?;
        if loss.len() != torque.len() * speed.len() {
            return Err(format!(
                "loss must have {} rows of {} values (one row per torque node), has {} values",
                torque.len(),
                speed.len(),
                loss.len()
            ));
        }
        if loss.iter().any(|v| !v.is_finite() || *v < 0.0 || *v > 1.0) {
            return Err("loss values must be shares of P_max_EM in [0, 1]".into());
        }
        let (torque_guess, speed_guess) = (Guess::of(&torque), Guess::of(&speed));
        let max_share = loss.iter().fold(0.0, |a: f64, b| a.max(*b));
        let n = speed.len();
        let at = |j: usize, i: usize| loss[j * n + i];
        let cells = (0..torque.len() - 1)
            .flat_map(|j| (0..n - 1).map(move |i| (j, i)))
            .map(|(j, i)| [at(j, i), at(j, i + 1), at(j + 1, i), at(j + 1, i + 1)])
            .collect();
        let even = torque_guess.even && speed_guess.even;
        Ok(LossMap { torque, speed, loss, torque_guess, speed_guess, max_share, even, cells })
    }

    /// Whether the map is empty (lossless).
    pub fn is_empty(&self) -> bool {
        self.loss.is_empty()
    }

    /// The largest loss [W] the map gives motor `m` anywhere (0 when empty).
    pub fn max_loss_w(&self, m: &LossScale) -> f64 {
        m.p_max * self.max_share
    }

    /// Loss [W] of motor `m` at rotor torque `t_nm` and speed `w_radps`. No allocation.
    // not inlined: the lossless model (no map) never calls it, and inlined it slows that path
    #[inline(never)]
    pub fn loss_w(&self, m: &LossScale, t_nm: f64, w_radps: f64) -> f64 {
        if self.even {
            self.loss_w_on::<true>(m, t_nm, w_radps)
        } else {
            self.loss_w_uneven(m, t_nm, w_radps)
        }
    }

    /// [`LossMap::loss_w`] with an uneven axis (or no map).
    // out of line: the even maps' lookups stay free of calls (no registers to save)
    #[inline(never)]
    fn loss_w_uneven(&self, m: &LossScale, t_nm: f64, w_radps: f64) -> f64 {
        self.loss_w_on::<false>(m, t_nm, w_radps)
    }

    #[inline(always)]
    fn loss_w_on<const EVEN: bool>(&self, m: &LossScale, t_nm: f64, w_radps: f64) -> f64 {
        match self.at_speed::<EVEN>(m, w_radps) {
            Some(s) => self.loss_at::<EVEN>(m, &s, t_nm),
            None => 0.0,
        }
    }

    /// The losses [W] of motor `m` at two torques at one speed (one speed lookup).
    #[inline(never)]
    pub fn loss_pair_w(&self, m: &LossScale, t1_nm: f64, t2_nm: f64, w_radps: f64) -> (f64, f64) {
        if self.even {
            self.loss_pair_w_on::<true>(m, t1_nm, t2_nm, w_radps)
        } else {
            self.loss_pair_w_uneven(m, t1_nm, t2_nm, w_radps)
        }
    }

    /// [`LossMap::loss_pair_w`] with an uneven axis (or no map).
    #[inline(never)]
    fn loss_pair_w_uneven(&self, m: &LossScale, t1_nm: f64, t2_nm: f64, w_radps: f64) -> (f64, f64) {
        self.loss_pair_w_on::<false>(m, t1_nm, t2_nm, w_radps)
    }

    #[inline(always)]
    fn loss_pair_w_on<const EVEN: bool>(&self, m: &LossScale, t1_nm: f64, t2_nm: f64, w_radps: f64) -> (f64, f64) {
        match self.at_speed::<EVEN>(m, w_radps) {
            Some(s) => (self.loss_at::<EVEN>(m, &s, t1_nm), self.loss_at::<EVEN>(m, &s, t2_nm)),
            None => (0.0, 0.0),
        }
    }

    /// The speed's cell for motor `m` (None: no loss, the map is empty or the input not finite).
    /// `EVEN`: both axes are evenly spaced (the map's `even`).
    #[inline(always)]
    fn at_speed<const EVEN: bool>(&self, m: &LossScale, w_radps: f64) -> Option<AtSpeed> {
        if self.loss.is_empty() || !m.valid {
            return None;
        }
        let w = w_radps.abs() * m.inv_w_max;
        // finite (w is ≥ 0 or NaN): one float compare
        if w < f64::INFINITY {
            let (cell, frac) = self.speed_guess.locate::<EVEN>(&self.speed, w);
            Some(AtSpeed { cell, frac, backward: w_radps < 0.0 })
        } else {
            None
        }
    }

    /// Bilinear loss [W] at rotor torque `t_nm` at the speed `s`.
    #[inline(always)]
    fn loss_at<const EVEN: bool>(&self, m: &LossScale, s: &AtSpeed, t_nm: f64) -> f64 {
        let t = if s.backward { -t_nm } else { t_nm } * m.inv_t_max;
        // finite: a float compare on |t|
        if t.abs() < f64::INFINITY {
            let (j, ft) = self.torque_guess.locate::<EVEN>(&self.torque, t);
            let (i, fw) = (s.cell, s.frac);
            let c = &self.cells[j * (self.speed.len() - 1) + i];
            let lo = c[0] + fw * (c[1] - c[0]);
            let hi = c[2] + fw * (c[3] - c[2]);
            m.p_max * (lo + ft * (hi - lo))
        } else {
            0.0
        }
    }

    /// Appends the map to an FMU state (the node counts, then the values).
    pub fn save(&self, w: &mut Writer) {
        w.u32(self.torque.len() as u32);
        w.u32(self.speed.len() as u32);
        for x in self.torque.iter().chain(&self.speed).chain(&self.loss) {
            w.f64(*x);
        }
    }

    /// Reads a map written by [`LossMap::save`], checked as a new one.
    pub fn restore(r: &mut Reader) -> Result<Self, String> {
        let (nt, ns) = (r.u32()? as usize, r.u32()? as usize);
        if nt == 0 && ns == 0 {
            return Ok(LossMap::default());
        }
        if nt > MAX_NODES || ns > MAX_NODES {
            return Err(format!("state has a loss map of {nt} × {ns} nodes (at most {MAX_NODES})"));
        }
        let mut read = |n: usize| (0..n).map(|_| r.f64()).collect::<Result<Vec<f64>, String>>();
        let (torque, speed) = (read(nt)?, read(ns)?);
        let loss = read(nt * ns)?;
        LossMap::new(torque, speed, loss).map_err(|e| format!("state has an invalid loss map: {e}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn motor() -> LossScale {
        LossScale::of(&MotorParams { p_max: 100e3, t_max: 250.0, w_max: 1000.0, j: 0.05, tc: 0.01 })
    }

    fn map() -> LossMap {
        // loss = 0.01 + 0.02·|t| + 0.03·w on a coarse grid: bilinear reproduces it exactly
        let torque = vec![-1.0, 0.0, 1.0];
        let speed = vec![0.0, 0.5, 1.0];
        let f = |t: f64, w: f64| 0.01 + 0.02 * t.abs() + 0.03 * w;
        let loss = torque.iter().flat_map(|t| speed.iter().map(move |w| f(*t, *w))).collect();
        LossMap::new(torque, speed, loss).unwrap()
    }

    #[test]
    fn the_loss_is_scaled_to_the_motor_and_interpolated() {
        let (m, l) = (motor(), map());
        let want = |t: f64, w: f64| 100e3 * (0.01 + 0.02 * (t / 250.0).abs() + 0.03 * w.abs() / 1000.0);
        for (t, w) in [(125.0, 250.0), (-125.0, 750.0), (250.0, 1000.0), (0.0, 0.0)] {
            assert!((l.loss_w(&m, t, w) - want(t, w)).abs() < 1e-6, "{t} {w}");
        }
        // the quadrant is relative to the rotation: motoring backwards = motoring forwards
        assert_eq!(l.loss_w(&m, -100.0, -300.0), l.loss_w(&m, 100.0, 300.0));
        // held at the edges
        assert_eq!(l.loss_w(&m, 400.0, 2000.0), l.loss_w(&m, 250.0, 1000.0));
        assert_eq!(LossMap::default().loss_w(&m, 100.0, 300.0), 0.0);
    }

    #[test]
    fn an_unevenly_spaced_map_finds_the_same_cells_as_a_search() {
        // nodes bunched near 0 torque and low speed: the first guess is often wrong there
        let torque = vec![-1.0, -0.3, -0.1, -0.02, 0.0, 0.02, 0.1, 0.3, 1.0];
        let speed = vec![0.0, 0.01, 0.05, 0.2, 1.0];
        let loss: Vec<f64> = (0..torque.len() * speed.len()).map(|k| 0.001 * (k * k % 17) as f64).collect();
        let l = LossMap::new(torque.clone(), speed.clone(), loss.clone()).unwrap();
        let m = motor();
        let bilinear = |t: f64, w: f64| {
            let cell = |a: &[f64], x: f64| {
                let x = x.clamp(a[0], a[a.len() - 1]);
                locate(a, x, usize::MAX)
            };
            let ((j, ft), (i, fw)) = (cell(&torque, t), cell(&speed, w));
            let at = |j: usize, i: usize| loss[j * speed.len() + i];
            let lo = at(j, i) + fw * (at(j, i + 1) - at(j, i));
            let hi = at(j + 1, i) + fw * (at(j + 1, i + 1) - at(j + 1, i));
            100e3 * (lo + ft * (hi - lo))
        };
        for k in 0..2000 {
            let t = -300.0 + 0.3 * k as f64;
            let w = 0.6 * k as f64;
            // the map normalizes by multiplying with 1/T_max and 1/w_max (round-off apart)
            let want = bilinear(t * (1.0 / 250.0), w * (1.0 / 1000.0));
            assert!((l.loss_w(&m, t, w) - want).abs() <= 1e-12 * want.abs().max(1.0), "{t} {w}");
        }
    }

    #[test]
    fn an_evenly_spaced_map_interpolates_as_the_search_does() {
        let torque: Vec<f64> = (0..21).map(|k| -1.0 + 0.1 * k as f64).collect();
        let speed: Vec<f64> = (0..11).map(|k| 0.1 * k as f64).collect();
        let f = |t: f64, w: f64| 0.01 + 0.02 * t * t + 0.03 * w.powf(1.5) + 0.005 * t.abs();
        let loss: Vec<f64> = torque.iter().flat_map(|t| speed.iter().map(move |w| f(*t, *w))).collect();
        let l = LossMap::new(torque.clone(), speed.clone(), loss.clone()).unwrap();
        assert!(l.torque_guess.even && l.speed_guess.even);
        let m = motor();
        for k in 0..3000 {
            let (t, w) = (-300.0 + 0.2 * k as f64, -100.0 + 0.4 * k as f64);
            let tn = if w < 0.0 { -t } else { t } / 250.0;
            let cell = |a: &[f64], x: f64| locate(a, x.clamp(a[0], a[a.len() - 1]), usize::MAX);
            let ((j, ft), (i, fw)) = (cell(&torque, tn), cell(&speed, w.abs() / 1000.0));
            let at = |j: usize, i: usize| loss[j * speed.len() + i];
            let lo = at(j, i) + fw * (at(j, i + 1) - at(j, i));
            let hi = at(j + 1, i) + fw * (at(j + 1, i + 1) - at(j + 1, i));
            let want = 100e3 * (lo + ft * (hi - lo));
            assert!((l.loss_w(&m, t, w) - want).abs() <= 1e-9 * want, "{t} {w}");
        }
    }

    #[test]
    fn bad_maps_are_refused_with_the_reason() {
        let e = LossMap::new(vec![0.0, 1.0], vec![0.0, 1.0], vec![0.1; 3]).unwrap_err();
        assert!(e.contains("2 rows of 2 values"), "{e}");
        assert!(LossMap::new(vec![1.0, 0.0], vec![0.0, 1.0], vec![0.1; 4]).unwrap_err().contains("rise"));
        assert!(LossMap::new(vec![0.0, 2.0], vec![0.0, 1.0], vec![0.1; 4]).unwrap_err().contains("[-1, 1]"));
        assert!(LossMap::new(vec![0.0, 1.0], vec![0.0, 1.0], vec![-0.1; 4]).unwrap_err().contains("[0, 1]"));
    }

    #[test]
    fn a_map_survives_the_fmu_state() {
        let mut w = Writer::default();
        map().save(&mut w);
        LossMap::default().save(&mut w);
        let mut r = Reader::new(&w.buf);
        assert_eq!(LossMap::restore(&mut r).unwrap(), map());
        assert_eq!(LossMap::restore(&mut r).unwrap(), LossMap::default());
    }
}
