//! OpenVDB's node value encoding (`io/Compression.h`, `readCompressedValues`).
//!
//! For each node's value array the file holds (format >= 222):
//! 1. a metadata byte saying which inactive values were dropped:
//!    0 none (inactive = background), 1 inactive = -background,
//!    2 one inactive value stored, 3 selection mask, inactive in {bg, -bg},
//!    4 selection mask + one stored value (other = bg), 5 mask + two stored
//!    values, 6 all values stored;
//! 2. the stored inactive value(s), always in full precision;
//! 3. for codes 3..=5 a selection mask choosing between the two inactive values;
//! 4. the values: when the grid's `COMPRESS_ACTIVE_MASK` flag is set and the
//!    code is not 6, only the active ones, else all of them; as half floats if
//!    the grid was saved as half; zip- or blosc-wrapped per the grid's flags
//!    (an i64 byte count, negative meaning "stored raw"); an empty half array
//!    is written as nothing at all.
//!
//! Invariant: the output slice is fully written, and every byte count is
//! checked against what the value count implies before anything is read.

use super::blosc;
use super::error::Problem;
use super::input::Input;
use super::mask::Mask;
use std::io::Read;

pub(crate) const COMPRESS_ZIP: u32 = 0x1;
pub(crate) const COMPRESS_ACTIVE_MASK: u32 = 0x2;
pub(crate) const COMPRESS_BLOSC: u32 = 0x4;

/// A voxel value type of a grid: f32, f64 or 3-vectors of them.
pub trait VdbValue: Copy + Default + PartialEq + std::fmt::Debug + Send + Sync + 'static {
    /// Bytes of one value at full precision.
    const SIZE: usize;
    /// Bytes of one value when saved as half.
    const HALF_SIZE: usize;
    fn from_le(b: &[u8]) -> Self;
    fn from_half_le(b: &[u8]) -> Self;
    fn negate(self) -> Self;
    /// Scalar (1) or vector (3).
    const COMPONENTS: usize;
    /// Component `i` widened to f64 (exact).
    fn component(self, i: usize) -> f64;
}

fn f16_at(b: &[u8], i: usize) -> f32 {
    half::f16::from_bits(u16::from_le_bytes([b[2 * i], b[2 * i + 1]])).to_f32()
}
fn f32_at(b: &[u8], i: usize) -> f32 {
    f32::from_le_bytes([b[4 * i], b[4 * i + 1], b[4 * i + 2], b[4 * i + 3]])
}
fn f64_at(b: &[u8], i: usize) -> f64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[8 * i..8 * i + 8]);
    f64::from_le_bytes(a)
}

impl VdbValue for f32 {
    const COMPONENTS: usize = 1;
    fn component(self, _: usize) -> f64 {
        f64::from(self)
    }
    const SIZE: usize = 4;
    const HALF_SIZE: usize = 2;
    fn from_le(b: &[u8]) -> Self {
        f32_at(b, 0)
    }
    fn from_half_le(b: &[u8]) -> Self {
        f16_at(b, 0)
    }
    fn negate(self) -> Self {
        -self
    }
}
impl VdbValue for f64 {
    const COMPONENTS: usize = 1;
    fn component(self, _: usize) -> f64 {
        self
    }
    const SIZE: usize = 8;
    const HALF_SIZE: usize = 2;
    fn from_le(b: &[u8]) -> Self {
        f64_at(b, 0)
    }
    fn from_half_le(b: &[u8]) -> Self {
        f64::from(f16_at(b, 0))
    }
    fn negate(self) -> Self {
        -self
    }
}
impl VdbValue for [f32; 3] {
    const COMPONENTS: usize = 3;
    fn component(self, i: usize) -> f64 {
        f64::from(self[i])
    }
    const SIZE: usize = 12;
    const HALF_SIZE: usize = 6;
    fn from_le(b: &[u8]) -> Self {
        [f32_at(b, 0), f32_at(b, 1), f32_at(b, 2)]
    }
    fn from_half_le(b: &[u8]) -> Self {
        [f16_at(b, 0), f16_at(b, 1), f16_at(b, 2)]
    }
    fn negate(self) -> Self {
        self.map(|v| -v)
    }
}
impl VdbValue for [f64; 3] {
    const COMPONENTS: usize = 3;
    fn component(self, i: usize) -> f64 {
        self[i]
    }
    const SIZE: usize = 24;
    const HALF_SIZE: usize = 6;
    fn from_le(b: &[u8]) -> Self {
        [f64_at(b, 0), f64_at(b, 1), f64_at(b, 2)]
    }
    fn from_half_le(b: &[u8]) -> Self {
        [f16_at(b, 0), f16_at(b, 1), f16_at(b, 2)].map(f64::from)
    }
    fn negate(self) -> Self {
        self.map(|v| -v)
    }
}

/// Per-grid decoding settings.
pub struct Codec<T> {
    pub(crate) compression: u32,
    pub(crate) half: bool,
    pub(crate) background: T,
}

/// Reads one zip/blosc/raw chunk holding exactly `n` bytes.
pub(crate) fn read_chunk<'a>(
    inp: &mut Input<'a>,
    n: usize,
    compression: u32,
) -> Result<std::borrow::Cow<'a, [u8]>, Problem> {
    if compression & (COMPRESS_ZIP | COMPRESS_BLOSC) == 0 {
        return Ok(inp.bytes(n, "node values")?.into());
    }
    let at = inp.offset();
    let count = inp.i64("compressed byte count")?;
    if count <= 0 {
        let raw = count.checked_neg().and_then(|c| usize::try_from(c).ok());
        if raw != Some(n) {
            return Err(Problem::at(
                at,
                format!("expected a {n}-byte uncompressed chunk, found {count} as its size"),
            ));
        }
        return Ok(inp.bytes(n, "node values")?.into());
    }
    let c = usize::try_from(count).unwrap_or(usize::MAX);
    if c > inp.remaining() {
        return Err(Problem::at(
            at,
            format!("compressed chunk of {count} bytes runs past the end of the grid"),
        ));
    }
    let src = inp.bytes(c, "compressed node values")?;
    let out = if compression & COMPRESS_BLOSC != 0 {
        blosc::decompress(src, n).map_err(|m| Problem::at(at + 8, m))?
    } else {
        let mut out = Vec::with_capacity(n);
        // Read one byte more than expected so that an overlong stream is detected
        // without ever inflating more than n + 1 bytes.
        flate2::read::ZlibDecoder::new(src)
            .take(n as u64 + 1)
            .read_to_end(&mut out)
            .map_err(|e| Problem::at(at + 8, format!("corrupt zip data: {e}")))?;
        if out.len() != n {
            return Err(Problem::at(
                at + 8,
                format!("zip chunk inflated to {} bytes, expected {n}", out.len()),
            ));
        }
        out
    };
    Ok(out.into())
}

/// `readCompressedValues`: fills `dest` (one slot per node value).
pub(crate) fn read_values<T: VdbValue>(
    inp: &mut Input,
    dest: &mut [T],
    value_mask: &Mask,
    codec: &Codec<T>,
) -> Result<(), Problem> {
    let at = inp.offset();
    let meta = inp.u8("value compression metadata")?;
    if meta > 6 {
        return Err(Problem::at(at, format!("unknown node value compression metadata {meta}")));
    }
    let bg = codec.background;
    let mut inactive1 = bg;
    let mut inactive0 = if meta == 0 { bg } else { bg.negate() };
    if matches!(meta, 2 | 4 | 5) {
        inactive0 = T::from_le(inp.bytes(T::SIZE, "inactive value")?);
        if meta == 5 {
            inactive1 = T::from_le(inp.bytes(T::SIZE, "inactive value")?);
        }
    }
    let mut selection = Mask::new(dest.len());
    if matches!(meta, 3..=5) {
        selection = Mask::read(inp, dest.len(), "selection mask")?;
    }
    let masked = codec.compression & COMPRESS_ACTIVE_MASK != 0 && meta != 6;
    let count = if masked { value_mask.count_on() } else { dest.len() };
    let size = if codec.half { T::HALF_SIZE } else { T::SIZE };
    // OpenVDB's HalfReader/HalfWriter skip an empty array entirely (no chunk
    // header), while full-precision arrays always carry one.
    let bytes = if codec.half && count == 0 {
        (&[][..]).into()
    } else {
        read_chunk(inp, count * size, codec.compression)?
    };
    let value = |i: usize| {
        let b = &bytes[i * size..(i + 1) * size];
        if codec.half { T::from_half_le(b) } else { T::from_le(b) }
    };
    if count == dest.len() {
        for (i, d) in dest.iter_mut().enumerate() {
            *d = value(i);
        }
    } else {
        let mut k = 0;
        for (i, d) in dest.iter_mut().enumerate() {
            if value_mask.is_on(i) {
                *d = value(k);
                k += 1;
            } else {
                *d = if selection.is_on(i) { inactive1 } else { inactive0 };
            }
        }
    }
    Ok(())
}
