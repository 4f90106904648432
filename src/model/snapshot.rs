//! Saving and restoring the model's dynamic state (what evolves in time and cannot be rebuilt
//! from the parameters) as a flat little-endian byte stream. Each block that has such state
//! implements [`Snapshot`]; the model calls its blocks in a fixed order. The file format around
//! it (magic, version, GUID, variables, checksum) is the interface layer's
//! (`crate::fmu::state`).

/// A block's dynamic state, written and read back in the same order. `restore` checks what it
/// reads (flags, counts) and leaves the block unusable only together with an error, which the
/// caller then discards.
pub trait Snapshot {
    /// Appends the state to `w`.
    fn save(&self, w: &mut Writer);
    /// Reads the state written by [`Snapshot::save`] back from `r`.
    fn restore(&mut self, r: &mut Reader) -> Result<(), String>;
}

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

impl Reader<'_> {
    /// Bytes read so far.
    pub fn position(&self) -> usize {
        self.pos
    }

    /// An optional value: a presence flag, then the value (0 when absent).
    pub fn option_f64(&mut self) -> Result<Option<f64>, String> {
        let has = self.bool()?;
        let x = self.f64()?;
        Ok(has.then_some(x))
    }
}

impl Writer {
    /// An optional value: a presence flag, then the value (0 when absent).
    pub fn option_f64(&mut self, x: Option<f64>) {
        self.u8(x.is_some() as u8);
        self.f64(x.unwrap_or(0.0));
    }
}
