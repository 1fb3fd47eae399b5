//! A bounds-checked little-endian cursor over bytes of a `.vdb` file.
//!
//! Invariant: every read checks the remaining length first, so a count or size
//! taken from the file can never make the reader allocate more than the bytes
//! that are actually present. Positions reported in errors are absolute file
//! offsets (`base + pos`), so a message points at the byte a hex dump shows.

use super::error::Problem;

/// Cursor over a byte slice that starts at absolute file offset `base`.
pub struct Input<'a> {
    data: &'a [u8],
    pos: usize,
    base: u64,
}

impl<'a> Input<'a> {
    pub(crate) fn new(data: &'a [u8], base: u64) -> Self {
        Input { data, pos: 0, base }
    }

    /// Absolute file offset of the next byte.
    pub(crate) fn offset(&self) -> u64 {
        self.base + self.pos as u64
    }

    pub(crate) fn remaining(&self) -> usize {
        self.data.len() - self.pos
    }

    /// Moves to an absolute file offset inside this slice.
    pub(crate) fn seek(&mut self, offset: u64) -> Result<(), Problem> {
        let end = self.base + self.data.len() as u64;
        if offset < self.base || offset > end {
            return Err(Problem::at(
                self.offset(),
                format!("offset {offset} lies outside the grid's bytes {}..{end}", self.base),
            ));
        }
        self.pos = (offset - self.base) as usize;
        Ok(())
    }

    /// Takes `n` bytes, or fails with `what` naming the item being read.
    pub(crate) fn bytes(&mut self, n: usize, what: &str) -> Result<&'a [u8], Problem> {
        if n > self.remaining() {
            return Err(Problem::truncated(
                self.offset(),
                format!("truncated: {what} needs {n} bytes but only {} remain", self.remaining()),
            ));
        }
        let s = &self.data[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    pub(crate) fn array<const N: usize>(&mut self, what: &str) -> Result<[u8; N], Problem> {
        let b = self.bytes(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(b);
        Ok(a)
    }

    pub(crate) fn u8(&mut self, what: &str) -> Result<u8, Problem> {
        Ok(self.array::<1>(what)?[0])
    }
    pub(crate) fn u32(&mut self, what: &str) -> Result<u32, Problem> {
        Ok(u32::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn i32(&mut self, what: &str) -> Result<i32, Problem> {
        Ok(i32::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn i64(&mut self, what: &str) -> Result<i64, Problem> {
        Ok(i64::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn f64(&mut self, what: &str) -> Result<f64, Problem> {
        Ok(f64::from_le_bytes(self.array(what)?))
    }
    pub(crate) fn vec3d(&mut self, what: &str) -> Result<[f64; 3], Problem> {
        Ok([self.f64(what)?, self.f64(what)?, self.f64(what)?])
    }
    pub(crate) fn coord(&mut self, what: &str) -> Result<[i32; 3], Problem> {
        Ok([self.i32(what)?, self.i32(what)?, self.i32(what)?])
    }

    /// OpenVDB's `readString`: a u32 byte count followed by the bytes (no NUL).
    pub(crate) fn string(&mut self, what: &str) -> Result<String, Problem> {
        let at = self.offset();
        let n = self.u32(what)? as usize;
        let b = self.bytes(n, what)?;
        String::from_utf8(b.to_vec()).map_err(|_| Problem::at(at, format!("{what} is not valid UTF-8")))
    }
}
