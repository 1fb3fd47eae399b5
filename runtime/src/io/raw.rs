//! Raw volumes: a headerless `.raw` array plus a `.json` sidecar, as in
//! `reference/cloud64/`.
//!
//! Sidecar keys: `dims` `[nx, ny, nz]`; `dtype` (`float16`, `float32`,
//! `float64`, `uint8`, `uint16`); `endianness` (`little` / `big`, default
//! little); `world_bounds_min` / `world_bounds_max`; optional
//! `sha256_of_raw` (verified when loading); optional `files.raw` naming the
//! data file (default: the sidecar's stem + `.raw`). The layout is x fastest
//! (`value(x, y, z) = data[(z * ny + y) * nx + x]`), cell-centred: voxel `i`'s
//! centre is at `min + (i + 0.5) * (max - min) / n`, which is exactly a dense
//! field over `[0, n - 1]` with a matrix mapping of local space onto the
//! world bounds. Floats load into f32 storage (f16 / f64 keep their
//! precision); integers are normalized to `[0, 1]` in f32.

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde_json::Value;

use super::{FieldDesc, FileError, FormatReader};
use crate::field::{
    Box3i, DenseField, Field, FieldData, FieldKind, Mapping, MetaValue, Metadata, Precision, Voxels,
};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Dtype {
    F16,
    F32,
    F64,
    U8,
    U16,
}

impl Dtype {
    fn bytes(self) -> usize {
        match self {
            Dtype::U8 => 1,
            Dtype::F16 | Dtype::U16 => 2,
            Dtype::F32 => 4,
            Dtype::F64 => 8,
        }
    }
}

/// An open raw volume (sidecar parsed, data not read).
pub struct RawReader {
    raw_path: PathBuf,
    json_path: PathBuf,
    dtype: Dtype,
    big_endian: bool,
    sha256: Option<String>,
    fields: Vec<FieldDesc>,
}

fn json_err(path: &Path, msg: impl Into<String>) -> FileError {
    FileError::new(path, None, msg)
}

impl RawReader {
    /// Opens `x.raw` (reading `x.json`) or `x.json` directly.
    pub fn open(path: &Path) -> Result<RawReader, FileError> {
        let json_path = if path.extension().is_some_and(|e| e == "json") {
            path.to_path_buf()
        } else {
            path.with_extension("json")
        };
        let text = std::fs::read_to_string(&json_path)
            .map_err(|e| json_err(&json_path, format!("cannot read the raw sidecar: {e}")))?;
        let v: Value =
            serde_json::from_str(&text).map_err(|e| json_err(&json_path, format!("invalid JSON: {e}")))?;
        let dims = v
            .get("dims")
            .and_then(Value::as_array)
            .filter(|a| a.len() == 3)
            .ok_or_else(|| json_err(&json_path, "'dims' must be an array of 3 integers"))?;
        let mut res = [0u32; 3];
        for (a, d) in dims.iter().enumerate() {
            let n = d
                .as_u64()
                .filter(|&n| n >= 1 && n <= i32::MAX as u64)
                .ok_or_else(|| json_err(&json_path, format!("'dims'[{a}] must be a positive integer")))?;
            res[a] = n as u32;
        }
        let dtype = match v.get("dtype").and_then(Value::as_str) {
            Some("float16") | Some("half") => Dtype::F16,
            Some("float32") | Some("float") => Dtype::F32,
            Some("float64") | Some("double") => Dtype::F64,
            Some("uint8") => Dtype::U8,
            Some("uint16") => Dtype::U16,
            Some(other) => {
                return Err(json_err(&json_path, format!("unsupported dtype '{other}'")));
            }
            None => return Err(json_err(&json_path, "missing 'dtype'")),
        };
        let big_endian = match v.get("endianness").and_then(Value::as_str) {
            None | Some("little") => false,
            Some("big") => true,
            Some(other) => {
                return Err(json_err(&json_path, format!("unknown endianness '{other}'")));
            }
        };
        let vec3 = |key: &str| -> Result<DVec3, FileError> {
            let a = v
                .get(key)
                .and_then(Value::as_array)
                .filter(|a| a.len() == 3)
                .ok_or_else(|| json_err(&json_path, format!("'{key}' must be 3 numbers")))?;
            let mut out = [0.0; 3];
            for (i, x) in a.iter().enumerate() {
                out[i] = x
                    .as_f64()
                    .filter(|x| x.is_finite())
                    .ok_or_else(|| json_err(&json_path, format!("'{key}'[{i}] is not finite")))?;
            }
            Ok(DVec3::from_array(out))
        };
        let (lo, hi) = (vec3("world_bounds_min")?, vec3("world_bounds_max")?);
        if !(hi.cmpgt(lo).all()) {
            return Err(json_err(&json_path, "world_bounds_max must exceed world_bounds_min on every axis"));
        }
        let raw_name = v.get("files").and_then(|f| f.get("raw")).and_then(Value::as_str).map(PathBuf::from);
        let raw_path = match raw_name {
            // Only a bare file name next to the sidecar is honoured, so a
            // sidecar cannot point the reader elsewhere on the disk.
            Some(n) if n.components().count() == 1 => json_path.with_file_name(n),
            _ => json_path.with_extension("raw"),
        };
        let sha256 = v.get("sha256_of_raw").and_then(Value::as_str).map(str::to_ascii_lowercase);
        let extents = Box3i::from_res(res);
        let voxels = extents.voxel_count().map_err(|e| json_err(&json_path, e.0))?;
        let mapping = Mapping::world_box(lo, hi).map_err(|e| json_err(&json_path, e.0))?;
        let name = json_path.file_stem().and_then(|s| s.to_str()).unwrap_or("field").to_string();
        let attribute =
            name.split(['_', '.']).next().filter(|s| !s.is_empty()).unwrap_or("density").to_string();
        let precision = match dtype {
            Dtype::F16 => Precision::F16,
            Dtype::F64 => Precision::F64,
            _ => Precision::F32,
        };
        let mut metadata = Metadata::new();
        for key in ["generator", "layout", "sample_positions"] {
            if let Some(s) = v.get(key).and_then(Value::as_str) {
                metadata.insert(key.to_string(), MetaValue::Str(s.to_string()));
            }
        }
        let desc = FieldDesc {
            name,
            attribute,
            kind: FieldKind::Dense,
            components: 1,
            precision,
            extents,
            data_window: extents,
            mapping,
            active_voxels: voxels,
            block_order: None,
            metadata,
        };
        Ok(RawReader { raw_path, json_path, dtype, big_endian, sha256, fields: vec![desc] })
    }

    fn read(&self) -> Result<Field, FileError> {
        let desc = &self.fields[0];
        let fname = Some(desc.attribute.as_str());
        let n = desc.extents.voxel_count().map_err(|e| FileError::new(&self.json_path, fname, e.0))?;
        let expect = n
            .checked_mul(self.dtype.bytes() as u64)
            .ok_or_else(|| FileError::new(&self.json_path, fname, "size overflows"))?;
        crate::field::check_alloc(n, self.dtype.bytes())
            .map_err(|e| FileError::new(&self.raw_path, fname, e.0))?;
        let meta = std::fs::metadata(&self.raw_path)
            .map_err(|e| FileError::new(&self.raw_path, fname, format!("cannot open: {e}")))?;
        if meta.len() != expect {
            return Err(FileError::new(
                &self.raw_path,
                fname,
                format!(
                    "holds {} bytes but dims {:?} of {:?} need {expect}",
                    meta.len(),
                    desc.extents.size().unwrap_or_default(),
                    self.dtype
                ),
            ));
        }
        let bytes = std::fs::read(&self.raw_path)
            .map_err(|e| FileError::new(&self.raw_path, fname, format!("cannot read: {e}")))?;
        if let Some(want) = &self.sha256 {
            let got = hex(&sha256(&bytes));
            if &got != want {
                return Err(FileError::new(
                    &self.raw_path,
                    fname,
                    format!("sha256 mismatch: the sidecar says {want}, the data hashes to {got}"),
                ));
            }
        }
        let be = self.big_endian;
        let word = |c: &[u8]| -> u64 {
            let mut v = 0u64;
            if be {
                for &b in c {
                    v = (v << 8) | u64::from(b);
                }
            } else {
                for &b in c.iter().rev() {
                    v = (v << 8) | u64::from(b);
                }
            }
            v
        };
        let sz = self.dtype.bytes();
        let chunks = bytes.chunks_exact(sz);
        let voxels = match self.dtype {
            Dtype::F16 => Voxels::F16(chunks.map(|c| half::f16::from_bits(word(c) as u16)).collect()),
            Dtype::F32 => Voxels::F32(chunks.map(|c| f32::from_bits(word(c) as u32)).collect()),
            Dtype::F64 => Voxels::F64(chunks.map(|c| f64::from_bits(word(c))).collect()),
            Dtype::U8 => Voxels::F32(chunks.map(|c| word(c) as f32 / 255.0).collect()),
            Dtype::U16 => Voxels::F32(chunks.map(|c| word(c) as f32 / 65535.0).collect()),
        };
        let dense = DenseField::from_voxels(desc.extents, desc.data_window, 1, voxels)
            .map_err(|e| FileError::new(&self.raw_path, fname, e.0))?;
        Ok(Field::new(
            desc.name.clone(),
            desc.attribute.clone(),
            desc.mapping.clone(),
            FieldData::Dense(dense),
        )
        .with_metadata(desc.metadata.clone()))
    }
}

impl FormatReader for RawReader {
    fn fields(&self) -> &[FieldDesc] {
        &self.fields
    }

    fn load(&self, index: usize) -> Result<Field, FileError> {
        if index != 0 {
            return Err(FileError::new(
                &self.raw_path,
                None,
                format!("a raw file has one field, not {}", index + 1),
            ));
        }
        self.read()
    }
}

/// Encodes a dense scalar grid as a little-endian float16 `.raw` and its
/// `.json` sidecar (keys as in the module docs, with `sha256_of_raw` and
/// `files.raw = "<stem>.raw"`), so that [`RawReader`] reads back exactly
/// the f16-rounded `values` with the voxel centres the module docs state.
/// `values` are x fastest, `(z * ny + y) * nx + x`. Deterministic: the same
/// input gives the same bytes (the sidecar's keys are written in a fixed
/// order). Errors name what is wrong with the input.
pub fn encode_f16(
    stem: &str,
    res: [u32; 3],
    values: &[f32],
    min: DVec3,
    max: DVec3,
    generator: &str,
) -> Result<(Vec<u8>, String), String> {
    let n: u64 = res.iter().map(|&r| u64::from(r)).product();
    if res.contains(&0) || n != values.len() as u64 {
        return Err(format!("dims {res:?} need {n} values, got {}", values.len()));
    }
    if !(max.cmpgt(min).all() && min.is_finite() && max.is_finite()) {
        return Err(format!("world bounds {min} .. {max} are not a finite box with max > min"));
    }
    if let Some(v) = values.iter().find(|v| !v.is_finite()) {
        return Err(format!("value {v} is not finite"));
    }
    let mut raw = Vec::with_capacity(values.len() * 2);
    for v in values {
        raw.extend_from_slice(&half::f16::from_f32(*v).to_bits().to_le_bytes());
    }
    let num = |v: DVec3| format!("[{}, {}, {}]", v.x, v.y, v.z);
    let json = format!(
        "{{\n  \"dims\": [{}, {}, {}],\n  \"dtype\": \"float16\",\n  \"endianness\": \"little\",\n  \
         \"world_bounds_min\": {},\n  \"world_bounds_max\": {},\n  \"layout\": \"x fastest: (z * ny + y) * nx + x\",\n  \
         \"sample_positions\": \"cell-centred: min + (i + 0.5) * (max - min) / n\",\n  \"generator\": {},\n  \
         \"files\": {{ \"raw\": {} }},\n  \"sha256_of_raw\": \"{}\"\n}}\n",
        res[0],
        res[1],
        res[2],
        num(min),
        num(max),
        Value::String(generator.to_string()),
        Value::String(format!("{stem}.raw")),
        hex(&sha256(&raw)),
    );
    Ok((raw, json))
}

fn hex(d: &[u8]) -> String {
    d.iter().map(|b| format!("{b:02x}")).collect()
}

/// SHA-256 (FIPS 180-4), for verifying sidecar checksums without a
/// dependency.
pub fn sha256(data: &[u8]) -> [u8; 32] {
    const K: [u32; 64] = [
        0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4, 0xab1c5ed5,
        0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe, 0x9bdc06a7, 0xc19bf174,
        0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f, 0x4a7484aa, 0x5cb0a9dc, 0x76f988da,
        0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7, 0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967,
        0x27b70a85, 0x2e1b2138, 0x4d2c6dfc, 0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85,
        0xa2bfe8a1, 0xa81a664b, 0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070,
        0x19a4c116, 0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
        0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7, 0xc67178f2,
    ];
    let mut h: [u32; 8] =
        [0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a, 0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19];
    let bit_len = (data.len() as u64).wrapping_mul(8);
    let mut tail = Vec::with_capacity(128);
    let full = data.len() / 64 * 64;
    tail.extend_from_slice(&data[full..]);
    tail.push(0x80);
    while tail.len() % 64 != 56 {
        tail.push(0);
    }
    tail.extend_from_slice(&bit_len.to_be_bytes());
    let mut block = |chunk: &[u8]| {
        let mut w = [0u32; 64];
        for (i, c) in chunk.chunks_exact(4).enumerate() {
            w[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
        }
        for i in 16..64 {
            let s0 = w[i - 15].rotate_right(7) ^ w[i - 15].rotate_right(18) ^ (w[i - 15] >> 3);
            let s1 = w[i - 2].rotate_right(17) ^ w[i - 2].rotate_right(19) ^ (w[i - 2] >> 10);
            w[i] = w[i - 16].wrapping_add(s0).wrapping_add(w[i - 7]).wrapping_add(s1);
        }
        let [mut a, mut b, mut c, mut d, mut e, mut f, mut g, mut hh] = h;
        for i in 0..64 {
            let s1 = e.rotate_right(6) ^ e.rotate_right(11) ^ e.rotate_right(25);
            let ch = (e & f) ^ (!e & g);
            let t1 = hh.wrapping_add(s1).wrapping_add(ch).wrapping_add(K[i]).wrapping_add(w[i]);
            let s0 = a.rotate_right(2) ^ a.rotate_right(13) ^ a.rotate_right(22);
            let maj = (a & b) ^ (a & c) ^ (b & c);
            let t2 = s0.wrapping_add(maj);
            hh = g;
            g = f;
            f = e;
            e = d.wrapping_add(t1);
            d = c;
            c = b;
            b = a;
            a = t1.wrapping_add(t2);
        }
        for (x, y) in h.iter_mut().zip([a, b, c, d, e, f, g, hh]) {
            *x = x.wrapping_add(y);
        }
    };
    for chunk in data[..full].chunks_exact(64) {
        block(chunk);
    }
    for chunk in tail.chunks_exact(64) {
        block(chunk);
    }
    let mut out = [0u8; 32];
    for (i, v) in h.iter().enumerate() {
        out[i * 4..i * 4 + 4].copy_from_slice(&v.to_be_bytes());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sha256_known_answers() {
        assert_eq!(hex(&sha256(b"")), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
        assert_eq!(hex(&sha256(b"abc")), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
        // Two-block message from FIPS 180-4's examples.
        assert_eq!(
            hex(&sha256(b"abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq")),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"
        );
    }

    /// `encode_f16` writes what the reader reads: the f16-rounded values,
    /// x fastest, cell-centred in the given box, with a checksum the
    /// reader verifies; bad input is refused with what is wrong.
    #[test]
    fn encode_f16_round_trips_and_refuses_bad_input() {
        let res = [3, 2, 2];
        let values: Vec<f32> = (0..12).map(|i| i as f32 * 0.1 + 1e-4).collect();
        let (lo, hi) = (DVec3::new(-1.0, 0.0, 2.0), DVec3::new(0.5, 1.0, 2.5));
        let (raw, json) = encode_f16("density_t", res, &values, lo, hi, "test").unwrap();
        let dir = std::env::temp_dir().join(format!("nimbus-raw-encode-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("density_t.raw"), &raw).unwrap();
        std::fs::write(dir.join("density_t.json"), &json).unwrap();
        let r = RawReader::open(&dir.join("density_t.raw")).unwrap();
        let f = r.read().unwrap();
        assert_eq!(f.attribute, "density");
        for (i, v) in values.iter().enumerate() {
            let ijk = [(i % 3) as i32, ((i / 3) % 2) as i32, (i / 6) as i32];
            assert_eq!(f.voxel_f64(ijk, 0), half::f16::from_f32(*v).to_f64(), "voxel {ijk:?}");
        }
        let centre = f.mapping_at(0.0).voxel_to_world(DVec3::splat(0.5));
        assert!((centre - DVec3::new(-0.75, 0.25, 2.125)).length() < 1e-12, "{centre}");
        // A corrupted byte fails the checksum.
        let mut bad = raw.clone();
        bad[0] ^= 1;
        std::fs::write(dir.join("density_t.raw"), &bad).unwrap();
        assert!(
            RawReader::open(&dir.join("density_t.raw"))
                .unwrap()
                .read()
                .unwrap_err()
                .to_string()
                .contains("sha256")
        );
        std::fs::remove_dir_all(&dir).unwrap();
        let e = |r: Result<(Vec<u8>, String), String>| r.unwrap_err();
        assert!(e(encode_f16("d", res, &values[..11], lo, hi, "")).contains("need 12 values, got 11"));
        assert!(e(encode_f16("d", res, &values, hi, lo, "")).contains("max > min"));
        let mut nan = values.clone();
        nan[3] = f32::NAN;
        assert!(e(encode_f16("d", res, &nan, lo, hi, "")).contains("not finite"));
    }
}
