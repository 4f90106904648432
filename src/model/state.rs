//! Serialized FMU state (fmi2SerializeFMUstate): a versioned, checksummed byte format of
//! everything that evolves — every variable's value and the model's dynamic state. What can be
//! rebuilt from the parameters (throttle maps, discretizations) is rebuilt, not stored, so a
//! state is small (~2 KiB) and a restored model is exactly the one that was saved.
//!
//! Layout (little endian): magic "EVPS", format version (u32), GUID (length-prefixed), the
//! caller's header bytes, the variables (count, then per variable its type tag and value),
//! a model flag and the model's dynamic state, and an FNV-1a 64 checksum of all before it.
//! Anything that does not parse exactly — wrong magic, version, GUID, checksum, lengths, layout —
//! is rejected with a message, never trusted.

use super::generated::{self as g, GUID, N_VARS, VARIABLES};
use super::mcu::throttle_map::DrivingMode;
use super::sim::Model;
use super::vars::{VarType, Vars};

/// Bumped whenever the layout changes; older states are rejected with a clear message.
pub const FORMAT_VERSION: u32 = 2;
const MAGIC: &[u8; 4] = b"EVPS";

/// Appends values to a byte buffer.
#[derive(Default)]
pub struct Writer {
    pub buf: Vec<u8>,
}

impl Writer {
    pub fn u8(&mut self, x: u8) {
        self.buf.push(x);
    }
    pub fn u32(&mut self, x: u32) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_le_bytes());
    }
    pub fn f64(&mut self, x: f64) {
        self.u64(x.to_bits());
    }
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
}

/// Reads values back; every read is bounds-checked.
pub struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    pub fn new(buf: &'a [u8]) -> Self {
        Reader { buf, pos: 0 }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.pos.checked_add(n).filter(|e| *e <= self.buf.len()).ok_or("state is truncated")?;
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    pub fn u8(&mut self) -> Result<u8, String> {
        Ok(self.take(1)?[0])
    }
    pub fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    pub fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    pub fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_bits(self.u64()?))
    }
    pub fn bool(&mut self) -> Result<bool, String> {
        match self.u8()? {
            0 => Ok(false),
            1 => Ok(true),
            b => Err(format!("state has an invalid boolean byte {b}")),
        }
    }
    pub fn bytes(&mut self) -> Result<&'a [u8], String> {
        let n = self.u32()? as usize;
        self.take(n)
    }
}

fn fnv1a(b: &[u8]) -> u64 {
    b.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, x| (h ^ *x as u64).wrapping_mul(0x0000_0100_0000_01b3))
}

fn write_vars(w: &mut Writer, v: &Vars) {
    w.u32(N_VARS as u32);
    for (i, info) in VARIABLES.iter().enumerate() {
        match info.ty {
            VarType::Real => {
                w.u8(0);
                w.f64(g::get_real(v, i));
            }
            VarType::Integer => {
                w.u8(1);
                w.u32(g::get_integer(v, i) as u32);
            }
            VarType::Boolean => {
                w.u8(2);
                w.u8(g::get_boolean(v, i) as u8);
            }
            VarType::String => {
                w.u8(3);
                w.bytes(g::get_string(v, i).as_bytes());
            }
        }
    }
}

fn read_vars(r: &mut Reader) -> Result<Vars, String> {
    let n = r.u32()? as usize;
    if n != N_VARS {
        return Err(format!("state has {n} variables, this FMU {N_VARS}"));
    }
    let mut v = Vars::with_start_values();
    for (i, info) in VARIABLES.iter().enumerate() {
        let tag = r.u8()?;
        let want = match info.ty {
            VarType::Real => 0,
            VarType::Integer => 1,
            VarType::Boolean => 2,
            VarType::String => 3,
        };
        if tag != want {
            return Err(format!("state: {} has type tag {tag}, expected {want}", info.name));
        }
        match info.ty {
            VarType::Real => g::set_real(&mut v, i, r.f64()?),
            VarType::Integer => g::set_integer(&mut v, i, r.u32()? as i32),
            VarType::Boolean => g::set_boolean(&mut v, i, r.bool()?),
            VarType::String => {
                let s = std::str::from_utf8(r.bytes()?).map_err(|_| format!("state: {} is not UTF-8", info.name))?;
                g::set_string(&mut v, i, s);
            }
        }
    }
    Ok(v)
}

fn write_model(w: &mut Writer, m: &Model) {
    w.f64(m.t0);
    w.u64(m.next_tick);
    w.f64(m.t);
    w.u8(m.on_grid as u8);
    w.u32(m.mode as u32);
    let units: Vec<_> = m.powertrain.axles.iter().flat_map(|a| a.units()).collect();
    w.u32(units.len() as u32);
    for u in units {
        for x in u.x.iter() {
            w.f64(*x);
        }
        w.f64(u.cmd);
    }
    w.f64(m.powertrain.energy);
    for pid in m.slip_control.pids() {
        let (engaged, braking, integral, prev) = pid.state();
        w.u8(engaged as u8 | (braking as u8) << 1);
        w.f64(integral);
        w.u8(prev.is_some() as u8);
        w.f64(prev.unwrap_or(0.0));
    }
    for y in m.arbitration.output() {
        w.f64(y);
    }
    let (integral, prev_ref) = m.yaw_control.state();
    w.f64(integral);
    w.u8(prev_ref.is_some() as u8);
    w.f64(prev_ref.unwrap_or(0.0));
}

fn read_model(r: &mut Reader, vars: Vars) -> Result<Model, String> {
    let t0 = r.f64()?;
    // rebuild what follows from the parameters (validated again), then overwrite the dynamics
    let mut m = Model::new(vars, t0)?;
    m.next_tick = r.u64()?;
    m.t = r.f64()?;
    m.on_grid = r.bool()?;
    m.mode = DrivingMode::from_i32(r.u32()? as i32).ok_or("state has an invalid driving mode")?;
    let n = r.u32()? as usize;
    let have: usize = m.powertrain.axles.iter().map(|a| a.n_motor()).sum();
    if n != have {
        return Err(format!("state has {n} drive units, its parameters give {have}"));
    }
    for axle in m.powertrain.axles.iter_mut() {
        for u in axle.units_mut() {
            for k in 0..u.x.len() {
                u.x[k] = r.f64()?;
            }
            u.cmd = r.f64()?;
        }
    }
    m.powertrain.energy = r.f64()?;
    for pid in m.slip_control.pids_mut() {
        let flags = r.u8()?;
        if flags > 3 {
            return Err(format!("state has an invalid slip-controller flag byte {flags}"));
        }
        let integral = r.f64()?;
        let has_prev = r.bool()?;
        let prev = r.f64()?;
        pid.set_state((flags & 1 != 0, flags & 2 != 0, integral, has_prev.then_some(prev)));
    }
    let mut y = [0.0; 4];
    for v in &mut y {
        *v = r.f64()?;
    }
    m.arbitration.reset(y);
    let integral = r.f64()?;
    let has_prev = r.bool()?;
    let prev_ref = r.f64()?;
    m.yaw_control.set_state((integral, has_prev.then_some(prev_ref)));
    m.refresh_outputs();
    Ok(m)
}

/// Serializes `header` (the FMI layer's own bytes), the variables and, if built, the model.
pub fn serialize(header: &[u8], vars: &Vars, model: Option<&Model>) -> Vec<u8> {
    let mut w = Writer::default();
    w.buf.extend_from_slice(MAGIC);
    w.u32(FORMAT_VERSION);
    w.bytes(GUID.as_bytes());
    w.bytes(header);
    write_vars(&mut w, model.map_or(vars, |m| &m.vars));
    match model {
        Some(m) => {
            w.u8(1);
            write_model(&mut w, m);
        }
        None => w.u8(0),
    }
    let sum = fnv1a(&w.buf);
    w.u64(sum);
    w.buf
}

/// What a serialized state holds.
pub struct Restored<'a> {
    pub header: &'a [u8],
    pub vars: Vars,
    pub model: Option<Model>,
}

/// Parses and checks a serialized state completely; nothing of it is used unless all of it is
/// valid.
pub fn deserialize(bytes: &[u8]) -> Result<Restored<'_>, String> {
    if bytes.len() < MAGIC.len() + 8 || &bytes[..4] != MAGIC {
        return Err("not an EvPropulsion FMU state (bad magic)".into());
    }
    let (body, sum) = bytes.split_at(bytes.len() - 8);
    if fnv1a(body) != u64::from_le_bytes(sum.try_into().unwrap()) {
        return Err("FMU state is corrupted (checksum mismatch)".into());
    }
    let mut r = Reader::new(&body[4..]);
    let version = r.u32()?;
    if version != FORMAT_VERSION {
        return Err(format!("FMU state has format version {version}; this FMU reads version {FORMAT_VERSION}"));
    }
    let guid = r.bytes()?;
    if guid != GUID.as_bytes() {
        return Err(format!("FMU state is from another FMU (GUID {}), not {GUID}", String::from_utf8_lossy(guid)));
    }
    let header = r.bytes()?;
    let vars = read_vars(&mut r)?;
    let model = if r.bool()? { Some(read_model(&mut r, vars.clone())?) } else { None };
    if r.pos != body.len() - 4 {
        return Err("FMU state has trailing bytes".into());
    }
    Ok(Restored { header, vars, model })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::params::shipped;

    fn running() -> Model {
        let mut v = shipped("awd_2x2.toml").unwrap();
        v.params.slip.sc_active = true;
        v.params.vectoring.tv_active = true;
        v.params.yaw.closed_loop = true;
        v.inputs.yaw_rate = 0.05;
        v.inputs.gas_pedal = 0.7;
        v.inputs.vx = 8.0;
        v.inputs.wheel_speed = [8.0 / 0.344, 8.0 / 0.344, 12.0 / 0.344, 8.0 / 0.344];
        v.inputs.steering_wheel_angle = 0.5;
        let mut m = Model::new(v, 0.0).unwrap();
        for _ in 0..700 {
            m.do_step(m.time(), 1e-3).unwrap();
        }
        m
    }

    #[test]
    fn round_trip_continues_bit_identically() {
        let mut a = running();
        let bytes = serialize(b"hdr", &a.vars, Some(&a));
        let r = deserialize(&bytes).unwrap();
        assert_eq!(r.header, b"hdr");
        let mut b = r.model.unwrap();
        assert!(a.slip_control.pids()[2].is_engaged(), "the saved state has a live slip controller");
        assert!(a.yaw_control.state().0 != 0.0, "and a live yaw-moment integral");
        for _ in 0..500 {
            a.do_step(a.time(), 1e-3).unwrap();
            b.do_step(b.time(), 1e-3).unwrap();
            assert_eq!(a.vars.outputs, b.vars.outputs);
        }
        assert!(bytes.len() < 4096, "{}", bytes.len());
    }

    #[test]
    fn corrupted_or_foreign_bytes_are_rejected() {
        let m = running();
        let bytes = serialize(b"", &m.vars, Some(&m));
        for i in [0, 5, 20, bytes.len() / 2, bytes.len() - 1] {
            let mut bad = bytes.clone();
            bad[i] ^= 0x40;
            assert!(deserialize(&bad).is_err(), "flip at {i}");
        }
        assert!(deserialize(&bytes[..bytes.len() - 9]).is_err());
        assert!(deserialize(b"").is_err());
        assert!(deserialize(&[0u8; 3000]).is_err());
        assert!(deserialize(b"EVPS garbage garbage").is_err());
        // a well-formed state of another version: clear message
        let mut v2 = bytes.clone();
        v2[4] = 99;
        let body_len = v2.len() - 8;
        let sum = fnv1a(&v2[..body_len]);
        v2[body_len..].copy_from_slice(&sum.to_le_bytes());
        let e = deserialize(&v2).err().unwrap();
        assert!(e.contains("format version 99"), "{e}");
    }
}
