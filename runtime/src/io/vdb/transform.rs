//! OpenVDB transforms (`math/Transform.cc`, `math/Maps.h`): a map type name
//! followed by the map's own serialization.
//!
//! Linear maps are kept as the 4x4 index-to-world matrix in OpenVDB's
//! row-vector convention (`world = [i j k 1] * M`, translation in row 3), the
//! same convention as Field3D's Imath matrices. `NonlinearFrustumMap` keeps its
//! index bounding box, taper and depth and its second (linear) map.
//!
//! Serialized layouts (all f64, little-endian):
//! - `ScaleMap`, `UniformScaleMap`: scale, voxel size, inverse scale,
//!   inverse scale squared, inverse twice scale (5 Vec3d).
//! - `ScaleTranslateMap`, `UniformScaleTranslateMap`: translation, then the 5
//!   Vec3d of the scale map.
//! - `TranslationMap`: translation (1 Vec3d).
//! - `AffineMap`, `UnitaryMap`: a row-major 4x4 matrix (16 f64).
//! - `NonlinearFrustumMap`: bbox min, max (2 Vec3d), taper, depth, then a
//!   second map (type name + serialization; any linear map).
//!
//! Invariants of a constructed [`Transform`]: all numbers finite, the linear
//! part invertible, and for a frustum a non-degenerate box, taper > 0 and
//! depth > 0; so both directions of the mapping are always defined.

use super::error::Problem;
use super::input::Input;

/// Row-vector 4x4 matrix: `m[row][col]`.
pub type Mat4 = [[f64; 4]; 4];

/// An index-to-world transform as stored in the file.
#[derive(Debug, Clone, PartialEq)]
pub struct Transform {
    /// The map's registered name in the file, e.g. `UniformScaleMap`.
    pub map_type: String,
    pub map: Map,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Map {
    /// Any linear map: index-to-world matrix (row-vector convention).
    Linear(Mat4),
    /// `NonlinearFrustumMap`: index box, taper (ratio of the near face to the
    /// far face), depth (in the second map's units) and the second map.
    Frustum { bbox_min: [f64; 3], bbox_max: [f64; 3], taper: f64, depth: f64, second: Mat4 },
}

fn identity() -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn scale_translate(s: [f64; 3], t: [f64; 3]) -> Mat4 {
    let mut m = identity();
    for i in 0..3 {
        m[i][i] = s[i];
        m[3][i] = t[i];
    }
    m
}

fn det3(m: &Mat4) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Applies a row-vector affine matrix to a point.
pub fn apply(m: &Mat4, p: [f64; 3]) -> [f64; 3] {
    let mut o = [0.0; 3];
    for (c, oc) in o.iter_mut().enumerate() {
        *oc = p[0] * m[0][c] + p[1] * m[1][c] + p[2] * m[2][c] + m[3][c];
    }
    o
}

/// Inverse of an affine row-vector matrix (last column 0,0,0,1).
// Index loops mirror the cofactor formula.
#[allow(clippy::needless_range_loop)]
pub fn inverse_affine(m: &Mat4) -> Mat4 {
    let d = det3(m);
    let mut r = identity();
    // Inverse of the 3x3 part by cofactors.
    for i in 0..3 {
        for j in 0..3 {
            let (i1, i2) = ((j + 1) % 3, (j + 2) % 3);
            let (j1, j2) = ((i + 1) % 3, (i + 2) % 3);
            r[i][j] = (m[i1][j1] * m[i2][j2] - m[i1][j2] * m[i2][j1]) / d;
        }
    }
    let t = [m[3][0], m[3][1], m[3][2]];
    for c in 0..3 {
        r[3][c] = -(t[0] * r[0][c] + t[1] * r[1][c] + t[2] * r[2][c]);
    }
    r
}

impl Transform {
    /// Index space (voxel i at integer coordinate i) to world space.
    pub fn index_to_world(&self, p: [f64; 3]) -> [f64; 3] {
        match &self.map {
            Map::Linear(m) => apply(m, p),
            Map::Frustum { bbox_min, bbox_max, taper, depth, second } => {
                let (lx, lz) = (bbox_max[0] - bbox_min[0], bbox_max[2] - bbox_min[2]);
                let xo = 0.5 * (bbox_max[0] + bbox_min[0]);
                let yo = 0.5 * (bbox_max[1] + bbox_min[1]);
                let gamma = (1.0 / taper - 1.0) / depth;
                let z = (p[2] - bbox_min[2]) * depth / lz;
                let s = (gamma * z + 1.0) / lx;
                apply(second, [(p[0] - xo) * s, (p[1] - yo) * s, z])
            }
        }
    }

    /// World space to index space (the exact inverse of [`index_to_world`](Self::index_to_world)).
    pub fn world_to_index(&self, w: [f64; 3]) -> [f64; 3] {
        match &self.map {
            Map::Linear(m) => apply(&inverse_affine(m), w),
            Map::Frustum { bbox_min, bbox_max, taper, depth, second } => {
                let (lx, lz) = (bbox_max[0] - bbox_min[0], bbox_max[2] - bbox_min[2]);
                let xo = 0.5 * (bbox_max[0] + bbox_min[0]);
                let yo = 0.5 * (bbox_max[1] + bbox_min[1]);
                let gamma = (1.0 / taper - 1.0) / depth;
                let q = apply(&inverse_affine(second), w);
                let s = (gamma * q[2] + 1.0) / lx;
                [q[0] / s + xo, q[1] / s + yo, q[2] * lz / depth + bbox_min[2]]
            }
        }
    }

    /// The linear index-to-world matrix, if the map is linear.
    pub fn linear(&self) -> Option<&Mat4> {
        match &self.map {
            Map::Linear(m) => Some(m),
            Map::Frustum { .. } => None,
        }
    }
}

fn check_linear(m: &Mat4, at: u64, name: &str) -> Result<(), Problem> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Problem::at(at, format!("{name} has a non-finite number")));
    }
    if m[0][3] != 0.0 || m[1][3] != 0.0 || m[2][3] != 0.0 || m[3][3] != 1.0 {
        return Err(Problem::at(at, format!("{name} matrix is not affine (last column must be 0,0,0,1)")));
    }
    let d = det3(m);
    let scale = m.iter().take(3).flat_map(|r| r[..3].iter()).fold(0.0f64, |a, v| a.max(v.abs()));
    if d == 0.0 || d.abs() <= 1e-15 * scale * scale * scale {
        return Err(Problem::at(at, format!("{name} is singular (determinant {d:e})")));
    }
    Ok(())
}

fn read_linear(inp: &mut Input, name: &str) -> Result<Mat4, Problem> {
    let at = inp.offset();
    let m = match name {
        "UniformScaleMap" | "ScaleMap" => {
            let s = inp.vec3d("scale")?;
            inp.bytes(4 * 24, "scale map derived values")?;
            scale_translate(s, [0.0; 3])
        }
        "UniformScaleTranslateMap" | "ScaleTranslateMap" => {
            let t = inp.vec3d("translation")?;
            let s = inp.vec3d("scale")?;
            inp.bytes(4 * 24, "scale map derived values")?;
            scale_translate(s, t)
        }
        "TranslationMap" => scale_translate([1.0; 3], inp.vec3d("translation")?),
        "AffineMap" | "UnitaryMap" => {
            let mut m = [[0.0; 4]; 4];
            for row in m.iter_mut() {
                for v in row.iter_mut() {
                    *v = inp.f64("matrix")?;
                }
            }
            m
        }
        _ => {
            return Err(Problem::at(at, format!("transform map type '{name}' is not supported")));
        }
    };
    check_linear(&m, at, name)?;
    Ok(m)
}

pub(crate) fn read_transform(inp: &mut Input) -> Result<Transform, Problem> {
    let at = inp.offset();
    let map_type = inp.string("transform map type")?;
    let map = if map_type == "NonlinearFrustumMap" {
        let bbox_min = inp.vec3d("frustum bbox")?;
        let bbox_max = inp.vec3d("frustum bbox")?;
        let taper = inp.f64("frustum taper")?;
        let depth = inp.f64("frustum depth")?;
        let second_name = inp.string("frustum second map type")?;
        if second_name == "NonlinearFrustumMap" {
            return Err(Problem::at(at, "frustum map's second map is itself a frustum"));
        }
        let second = read_linear(inp, &second_name)?;
        let nums = bbox_min.iter().chain(&bbox_max).chain([&taper, &depth]);
        if nums.into_iter().any(|v| !v.is_finite()) {
            return Err(Problem::at(at, "frustum map has a non-finite number"));
        }
        if (0..3).any(|i| bbox_max[i] - bbox_min[i] <= 0.0) {
            return Err(Problem::at(at, format!("frustum map has an empty box {bbox_min:?}..{bbox_max:?}")));
        }
        if taper <= 0.0 || depth <= 0.0 {
            return Err(Problem::at(
                at,
                format!("frustum map needs taper > 0 and depth > 0, has {taper} and {depth}"),
            ));
        }
        Map::Frustum { bbox_min, bbox_max, taper, depth, second }
    } else {
        Map::Linear(read_linear(inp, &map_type)?)
    };
    Ok(Transform { map_type, map })
}
