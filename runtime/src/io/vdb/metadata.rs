//! OpenVDB metadata maps (`MetaMap::readMeta`): a u32 count, then per item a
//! name string, a type-name string, a u32 byte count and the value bytes.
//!
//! Known scalar and vector types are decoded (their byte count must match the
//! type); any other type (e.g. `__delayedload`) is skipped by its byte count
//! and recorded as [`MetaValue::Other`], as OpenVDB does for unknown types.

use super::error::Problem;
use super::input::Input;

/// One decoded metadata value.
#[derive(Debug, Clone, PartialEq)]
pub enum MetaValue {
    String(String),
    Bool(bool),
    Int32(i32),
    Int64(i64),
    Float(f32),
    Double(f64),
    Vec3i([i32; 3]),
    Vec3s([f32; 3]),
    Vec3d([f64; 3]),
    /// A type this reader does not decode: its type name and byte count.
    Other {
        type_name: String,
        len: usize,
    },
}

/// Metadata items in file order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Metadata(pub Vec<(String, MetaValue)>);

impl Metadata {
    pub fn get(&self, name: &str) -> Option<&MetaValue> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

pub(crate) fn read_meta(inp: &mut Input) -> Result<Metadata, Problem> {
    let count = inp.u32("metadata count")? as usize;
    // Each item takes at least 12 bytes, which bounds the count before we reserve.
    if count > inp.remaining() / 12 {
        return Err(Problem::at(
            inp.offset(),
            format!("metadata count {count} is impossible for the bytes left"),
        ));
    }
    let mut items = Vec::with_capacity(count);
    for _ in 0..count {
        let name = inp.string("metadata name")?;
        let type_name = inp.string("metadata type name")?;
        let at = inp.offset();
        let len = inp.u32("metadata size")? as usize;
        let b = inp.bytes(len, "metadata value")?;
        let need = |n: usize| {
            if len == n {
                Ok(())
            } else {
                Err(Problem::at(
                    at,
                    format!("metadata '{name}' of type {type_name} has {len} bytes, expected {n}"),
                ))
            }
        };
        let f32s = |i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let i32s = |i: usize| i32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
        let f64s = |i: usize| f64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
        let v = match type_name.as_str() {
            "string" => MetaValue::String(
                String::from_utf8(b.to_vec())
                    .map_err(|_| Problem::at(at, format!("metadata '{name}' is not valid UTF-8")))?,
            ),
            "bool" => {
                need(1)?;
                MetaValue::Bool(b[0] != 0)
            }
            "int32" => {
                need(4)?;
                MetaValue::Int32(i32s(0))
            }
            "int64" => {
                need(8)?;
                MetaValue::Int64(i64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            }
            "float" => {
                need(4)?;
                MetaValue::Float(f32s(0))
            }
            "double" => {
                need(8)?;
                MetaValue::Double(f64s(0))
            }
            "vec3i" => {
                need(12)?;
                MetaValue::Vec3i([i32s(0), i32s(4), i32s(8)])
            }
            "vec3s" => {
                need(12)?;
                MetaValue::Vec3s([f32s(0), f32s(4), f32s(8)])
            }
            "vec3d" => {
                need(24)?;
                MetaValue::Vec3d([f64s(0), f64s(8), f64s(16)])
            }
            _ => MetaValue::Other { type_name, len },
        };
        items.push((name, v));
    }
    Ok(Metadata(items))
}
