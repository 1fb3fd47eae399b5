//! Coarse field levels for previews: level `k` of a field has voxels `2^k`
//! times the size of the original's, each holding the box-filtered mean of
//! the `2^k x 2^k x 2^k` voxels it covers.
//!
//! # One halving
//!
//! A level is built from the one below it by [`halve`]. Per axis, coarse
//! voxel `I` covers the two fine voxels `2I + s` and `2I + s + 1`, where the
//! shift `s` is the parity of the fine data window's min (0 or 1), so the
//! coarse grid starts exactly at the fine data window. In continuous voxel
//! space `x_fine = 2 x_coarse + s`: coarse voxel `I`'s centre `I + 0.5`
//! sits at fine `2I + s + 1`, the midpoint of its two fine centres. The
//! coarse data window and extents are the smallest boxes of coarse voxels
//! covering the fine ones. The mapping is rewritten ([`coarse_mapping`]) so
//! that every world point keeps its place:
//!
//! * null mappings become matrix mappings (voxel space is no longer world
//!   space);
//! * matrix mappings get the coarse-local to fine-local affine map appended,
//!   per time sample (motion is kept);
//! * frustum mappings get the same map in screen space (x, y, and z for the
//!   perspective distribution); for the uniform distribution, whose local z
//!   is linear in camera depth between the planes `screen z = 0, 1`, the new
//!   planes are placed at the depths the coarse extents reach.
//!
//! When the fine extents are even-sized and even-aligned the map is the
//! identity and matrix and frustum mappings are kept as they are. Otherwise
//! a moving uniform frustum is exact at its time samples and, between
//! them, off by the difference between interpolating the composed and the
//! original planes (up to a few percent of a voxel in the tests; a
//! known limitation).
//!
//! # Values
//!
//! * Dense and sparse fields, scalar and vector: each coarse voxel is the
//!   mean of the fine voxels it covers that lie inside the fine data window
//!   (at an odd-sized edge that is 1 to 4 voxels, not 8: a box filter of
//!   the stored data, with no duplicated edge weight). On an even-sized
//!   data window the sum of the coarse voxels times 8 is the fine sum, so
//!   the mean density over the bounds is preserved to rounding. Odd sizes
//!   grow the data window by one fine voxel on that side.
//! * MAC fields: each coarse face is the mean of the 2 x 2 fine faces it
//!   covers (flux-preserving restriction), so divergence-free stays
//!   divergence-free; no kind is kept fine.
//! * Values are averaged in f64 and stored in the fine field's precision.
//!
//! # Sparsity and majorants
//!
//! Sparse fields keep their block structure in world space while the
//! blocks are large: the coarse block order is the fine order minus one
//! (down to [`MIN_ORDER`]), so coarse block `b` is exactly fine block `b`
//! halved, and a block that was empty (unallocated) stays empty with its
//! empty value; below [`MIN_ORDER`] each coarse block covers 2 x 2 x 2 fine
//! blocks and stays empty only when they all are, with one empty value.
//! Payload memory is then `1/8` per level; the block table and statistics
//! stay as large as the fine field's.
//!
//! The coarse field is sampled *instead of* the fine one, so its majorants
//! must bound the coarse samples, not the fine ones (a mean bounds
//! nothing): [`Field::new`] recomputes the block statistics
//! ([`super::stats`]) from the coarse voxels, and shaded volumes build their
//! majorants and traversal from the bound field's own statistics
//! (`crate::media::volume::majorant`), so they follow automatically.
//!
//! Loading a volume file's fields at a level is
//! [`crate::io::coarse`]'s.

use glam::{DMat4, DVec3};

use super::{
    Box3i, DenseField, Field, FieldData, FieldError, FrustumMapping, MacField, Mapping, MatrixMapping,
    MetaValue, Scalar, SparseField, SparseStore, ZDistribution,
};

/// Smallest sparse block order a halving produces (4^3 voxel blocks): below
/// it the block table would outweigh the voxels.
pub const MIN_ORDER: u32 = 2;
/// Largest level accepted (voxels 1024 times the original).
pub const MAX_LEVEL: u32 = 10;
/// Metadata key holding a coarsened field's level.
pub const LEVEL_KEY: &str = "nimbus_coarse_level";

/// Floor division by 2 of `v - s`.
fn half(v: i32, s: i32) -> i32 {
    (i64::from(v) - i64::from(s)).div_euclid(2) as i32
}

/// The coarse boxes of one halving: (extents, data window, shift).
pub fn coarse_boxes(extents: Box3i, data_window: Box3i) -> (Box3i, Box3i, [i32; 3]) {
    let s = data_window.min.map(|m| m.rem_euclid(2));
    let halve_box = |b: Box3i| {
        Box3i::new(
            std::array::from_fn(|a| half(b.min[a], s[a])),
            std::array::from_fn(|a| half(b.max[a], s[a])),
        )
    };
    (halve_box(extents), halve_box(data_window), s)
}

/// Scale and offset per axis of the map from coarse local space to fine
/// local space: `l_fine = alpha * l_coarse + beta`.
fn local_map(ext_f: Box3i, ext_c: Box3i, s: [i32; 3]) -> Result<([f64; 3], [f64; 3]), FieldError> {
    let rf = ext_f.size()?;
    let rc = ext_c.size()?;
    let alpha = std::array::from_fn(|a| 2.0 * rc[a] as f64 / rf[a] as f64);
    let beta = std::array::from_fn(|a| {
        (2.0 * f64::from(ext_c.min[a]) + f64::from(s[a]) - f64::from(ext_f.min[a])) / rf[a] as f64
    });
    Ok((alpha, beta))
}

/// The coarse level's mapping (see the module docs): world positions are
/// unchanged.
pub fn coarse_mapping(
    mapping: &Mapping,
    ext_f: Box3i,
    ext_c: Box3i,
    s: [i32; 3],
) -> Result<Mapping, FieldError> {
    let (alpha, beta) = local_map(ext_f, ext_c, s)?;
    let identity = alpha == [1.0; 3] && beta == [0.0; 3];
    let a = DMat4::from_translation(DVec3::from(beta)) * DMat4::from_scale(DVec3::from(alpha));
    Ok(match mapping {
        Mapping::Null => {
            let rf = ext_f.size()?.map(|v| v as f64);
            let origin = DVec3::from(ext_f.min.map(f64::from));
            let l2w = DMat4::from_translation(origin) * DMat4::from_scale(DVec3::from(rf));
            Mapping::Matrix(MatrixMapping::fixed(l2w * a)?)
        }
        _ if identity => mapping.clone(),
        Mapping::Matrix(m) => {
            Mapping::Matrix(MatrixMapping::new(m.samples().iter().map(|(t, l2w)| (*t, *l2w * a)).collect())?)
        }
        Mapping::Frustum(f) => {
            let z = f.z_distribution();
            let mut samples = Vec::with_capacity(f.samples().len());
            for ((t, ss2ws, cs2ws), (near, far)) in f.samples().iter().zip(f.planes()) {
                // Screen x, y = 2 local - 1 on both levels.
                let sx = |k: usize| (alpha[k], alpha[k] + 2.0 * beta[k] - 1.0);
                let (zs, zo) = match z {
                    ZDistribution::Perspective => (alpha[2], beta[2]),
                    ZDistribution::Uniform => {
                        let depth = |l: f64| near + l * (far - near);
                        let z0 = screen_z_at_depth(ss2ws, cs2ws, depth(beta[2]));
                        let z1 = screen_z_at_depth(ss2ws, cs2ws, depth(alpha[2] + beta[2]));
                        (z1 - z0, z0)
                    }
                };
                let (xs, xo) = sx(0);
                let (ys, yo) = sx(1);
                let m = DMat4::from_translation(DVec3::new(xo, yo, zo))
                    * DMat4::from_scale(DVec3::new(xs, ys, zs));
                samples.push((*t, *ss2ws * m, *cs2ws));
            }
            Mapping::Frustum(FrustumMapping::new(samples, z)?)
        }
    })
}

/// The screen-space z of a frustum sample's planes at camera depth `d`, on
/// the screen centre's ray (screen z planes are planes of constant depth).
fn screen_z_at_depth(ss2ws: &DMat4, cs2ws: &DMat4, d: f64) -> f64 {
    let ws2cs = cs2ws.inverse();
    let cn = ws2cs.project_point3(ss2ws.project_point3(DVec3::ZERO));
    let cf = ws2cs.project_point3(ss2ws.project_point3(DVec3::Z));
    let (dn, df) = (-cn.z, -cf.z);
    let t = (d - dn) / (df - dn);
    let p = cs2ws.project_point3(cn + (cf - cn) * t);
    ss2ws.inverse().project_point3(p).z
}

/// The fine voxels (inclusive, inside `dw_f`) that coarse voxel `c` covers
/// on axis `a`.
#[inline]
fn cover(c: i32, s: i32, lo: i32, hi: i32) -> (i32, i32) {
    let f0 = 2 * i64::from(c) + i64::from(s);
    (f0.max(i64::from(lo)) as i32, (f0 + 1).min(i64::from(hi)) as i32)
}

/// Mean of component `c` over the fine voxels coarse voxel `ijk` covers.
fn mean_voxel(f: &Field, dw_f: Box3i, s: [i32; 3], ijk: [i32; 3], c: usize) -> f64 {
    let r: [(i32, i32); 3] = std::array::from_fn(|a| cover(ijk[a], s[a], dw_f.min[a], dw_f.max[a]));
    let (mut sum, mut n) = (0.0, 0u32);
    for k in r[2].0..=r[2].1 {
        for j in r[1].0..=r[1].1 {
            for i in r[0].0..=r[0].1 {
                sum += f.voxel_f64([i, j, k], c);
                n += 1;
            }
        }
    }
    // n >= 1: a coarse voxel of the data window covers a fine one.
    sum / f64::from(n.max(1))
}

/// One level coarser (see the module docs).
pub fn halve(field: &Field) -> Result<Field, FieldError> {
    let ext_f = field.extents();
    let dw_f = field.data_window();
    let (ext_c, dw_c, s) = coarse_boxes(ext_f, dw_f);
    let mapping = coarse_mapping(&field.mapping, ext_f, ext_c, s)?;
    let precision = field.precision();
    let nc = field.components();
    let data = match field.data() {
        FieldData::Dense(_) => {
            let mut d = DenseField::zeros(ext_c, dw_c, nc, precision)?;
            for_each_voxel(dw_c, |ijk| {
                for c in 0..nc {
                    d.set_voxel(ijk, c, mean_voxel(field, dw_f, s, ijk, c))?;
                }
                Ok(())
            })?;
            FieldData::Dense(d)
        }
        FieldData::Sparse(sf) => FieldData::Sparse(halve_sparse(field, sf, ext_c, dw_c, s)?),
        FieldData::Mac(m) => FieldData::Mac(halve_mac(m, ext_c, dw_c, s)?),
    };
    Ok(Field::new(field.name.clone(), field.attribute.clone(), mapping, data)
        .with_metadata(field.metadata.clone()))
}

/// `levels` halvings of `field`; the result's metadata records the level
/// ([`LEVEL_KEY`], counting any level the input already had).
pub fn coarsen(field: &Field, levels: u32) -> Result<Field, FieldError> {
    if levels > MAX_LEVEL {
        return Err(FieldError(format!("field level {levels} is above the maximum {MAX_LEVEL}")));
    }
    let mut out = field.clone();
    for _ in 0..levels {
        out = halve(&out)?;
    }
    if levels > 0 {
        let base = match field.metadata.get(LEVEL_KEY) {
            Some(MetaValue::Int(k)) => *k,
            _ => 0,
        };
        out.metadata.insert(LEVEL_KEY.into(), MetaValue::Int(base + levels as i32));
    }
    Ok(out)
}

/// The level of a field made by [`coarsen`] (0 for a field as loaded).
pub fn level_of(field: &Field) -> u32 {
    match field.metadata.get(LEVEL_KEY) {
        Some(MetaValue::Int(k)) if *k > 0 => *k as u32,
        _ => 0,
    }
}

fn for_each_voxel(b: Box3i, mut f: impl FnMut([i32; 3]) -> Result<(), FieldError>) -> Result<(), FieldError> {
    for k in b.min[2]..=b.max[2] {
        for j in b.min[1]..=b.max[1] {
            for i in b.min[0]..=b.max[0] {
                f([i, j, k])?;
            }
        }
    }
    Ok(())
}

/// Component `c` of fine block `b`'s empty value.
fn empty_value(sf: &SparseField, b: usize, c: usize) -> f64 {
    let nc = sf.components();
    match sf.store() {
        SparseStore::F16(x) => x.empty_values()[b * nc + c].to_f64(),
        SparseStore::F32(x) => x.empty_values()[b * nc + c].to_f64(),
        SparseStore::F64(x) => x.empty_values()[b * nc + c].to_f64(),
    }
}

fn halve_sparse(
    field: &Field,
    sf: &SparseField,
    ext_c: Box3i,
    dw_c: Box3i,
    s: [i32; 3],
) -> Result<SparseField, FieldError> {
    let dw_f = sf.data_window();
    let nc = sf.components();
    let order = if sf.order() > MIN_ORDER { sf.order() - 1 } else { sf.order() };
    let mut out = SparseField::new(ext_c, dw_c, nc, sf.precision(), order)?;
    let bs = 1i32 << order;
    let fine_order = sf.order();
    let res = out.block_res();
    let mut values = vec![0.0f64; out.block_voxels() * nc];
    for bk in 0..res[2] {
        for bj in 0..res[1] {
            for bi in 0..res[0] {
                let b = [bi, bj, bk];
                // The block's coarse voxels inside the data window, and the
                // fine blocks they cover.
                let lo: [i32; 3] = std::array::from_fn(|a| dw_c.min[a] + b[a] as i32 * bs);
                let hi: [i32; 3] = std::array::from_fn(|a| (lo[a] + bs - 1).min(dw_c.max[a]));
                let fb: [(u32, u32); 3] = std::array::from_fn(|a| {
                    let f0 = cover(lo[a], s[a], dw_f.min[a], dw_f.max[a]).0;
                    let f1 = cover(hi[a], s[a], dw_f.min[a], dw_f.max[a]).1;
                    (((f0 - dw_f.min[a]) >> fine_order) as u32, ((f1 - dw_f.min[a]) >> fine_order) as u32)
                });
                if let Some(empty) = common_empty(sf, fb) {
                    out.set_empty_value(b, &empty)?;
                    continue;
                }
                for (v, slot) in values.chunks_mut(nc).enumerate() {
                    let local = [v & (bs as usize - 1), (v >> order) & (bs as usize - 1), v >> (2 * order)];
                    // Voxels hanging over the data window are never read;
                    // they repeat the edge.
                    let ijk: [i32; 3] = std::array::from_fn(|a| (lo[a] + local[a] as i32).min(hi[a]));
                    for (c, x) in slot.iter_mut().enumerate() {
                        *x = mean_voxel(field, dw_f, s, ijk, c);
                    }
                }
                let idx = out.block_index(b).unwrap_or(usize::MAX);
                out.set_block_index(idx, &values)?;
            }
        }
    }
    Ok(out)
}

/// The empty value shared by every fine block in the ranges `fb`, when all
/// of them are unallocated.
fn common_empty(sf: &SparseField, fb: [(u32, u32); 3]) -> Option<Vec<f64>> {
    let nc = sf.components();
    let mut empty: Option<Vec<f64>> = None;
    for k in fb[2].0..=fb[2].1 {
        for j in fb[1].0..=fb[1].1 {
            for i in fb[0].0..=fb[0].1 {
                let idx = sf.block_index([i, j, k])?;
                if sf.is_allocated(idx) {
                    return None;
                }
                let e: Vec<f64> = (0..nc).map(|c| empty_value(sf, idx, c)).collect();
                match &empty {
                    None => empty = Some(e),
                    Some(prev) if prev.iter().zip(&e).all(|(a, b)| a.to_bits() == b.to_bits()) => {}
                    Some(_) => return None,
                }
            }
        }
    }
    empty
}

fn halve_mac(m: &MacField, ext_c: Box3i, dw_c: Box3i, s: [i32; 3]) -> Result<MacField, FieldError> {
    let dw_f = m.data_window;
    let mut out = MacField::zeros(ext_c, dw_c, m.precision())?;
    for c in 0..3 {
        let mut faces = dw_c;
        faces.max[c] += 1;
        for_each_voxel(faces, |ijk| {
            // On axis c the coarse face is the fine face 2I + s (clamped to
            // the fine faces); across it, the mean over the covered cells.
            let r: [(i32, i32); 3] = std::array::from_fn(|a| {
                if a == c {
                    let f = (2 * i64::from(ijk[a]) + i64::from(s[a])).min(i64::from(dw_f.max[a]) + 1) as i32;
                    (f, f)
                } else {
                    cover(ijk[a], s[a], dw_f.min[a], dw_f.max[a])
                }
            });
            let (mut sum, mut n) = (0.0, 0u32);
            for k in r[2].0..=r[2].1 {
                for j in r[1].0..=r[1].1 {
                    for i in r[0].0..=r[0].1 {
                        sum += m.face_f64(c, [i, j, k]);
                        n += 1;
                    }
                }
            }
            out.set_face(c, ijk, sum / f64::from(n.max(1)))
        })?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::mapping::frustum_matrices;
    use crate::field::{Interp, Precision};
    use crate::math::mix64;

    /// A uniform random number in [0, 1) from a counter.
    fn rnd(i: u64) -> f64 {
        (mix64(i) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn rotated(scale: f64, angle: f64, offset: DVec3) -> DMat4 {
        DMat4::from_scale_rotation_translation(
            DVec3::splat(scale),
            glam::DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), angle),
            offset,
        )
    }

    /// Every mapping kind, with odd sizes and an odd min, and motion.
    fn mappings() -> Vec<(&'static str, Mapping)> {
        let (ss0, cs0) = frustum_matrices(DVec3::new(0.5, 1.0, 6.0), 1.0, 9.0, 0.6);
        let (ss1, cs1) = frustum_matrices(DVec3::new(0.8, 1.1, 6.5), 1.5, 10.0, 0.6);
        let frustum =
            |z| Mapping::Frustum(FrustumMapping::new(vec![(0.0, ss0, cs0), (1.0, ss1, cs1)], z).unwrap());
        vec![
            ("null", Mapping::Null),
            (
                "matrix",
                Mapping::Matrix(
                    MatrixMapping::new(vec![
                        (0.0, rotated(2.0, 0.3, DVec3::new(1.0, -2.0, 0.5))),
                        (1.0, rotated(2.5, 0.5, DVec3::new(1.5, -2.0, 0.0))),
                    ])
                    .unwrap(),
                ),
            ),
            ("frustum perspective", frustum(ZDistribution::Perspective)),
            ("frustum uniform", frustum(ZDistribution::Uniform)),
        ]
    }

    /// Coarse voxel I's centre lands on fine voxel-space 2I + s + 1 (the
    /// midpoint of its two fine centres), in world space, at any time.
    #[test]
    fn coarse_voxel_centres_keep_their_world_place() {
        let boxes = [
            (Box3i::new([-3, 1, 0], [9, 6, 4]), Box3i::new([-3, 1, 0], [9, 6, 4])),
            (Box3i::new([0, 0, 0], [15, 7, 11]), Box3i::new([0, 0, 0], [15, 7, 11])),
            (Box3i::new([0, 0, 0], [20, 20, 20]), Box3i::new([3, 2, 5], [14, 18, 9])),
        ];
        for (name, m) in mappings() {
            for (ext, dw) in boxes {
                let (ext_c, dw_c, s) = coarse_boxes(ext, dw);
                let mc = coarse_mapping(&m, ext, ext_c, s).unwrap();
                for t in [0.0, 0.3, 1.0] {
                    let (af, ac) = (m.at(t, ext), mc.at(t, ext_c));
                    for (n, ijk) in
                        [dw_c.min, dw_c.max, [dw_c.min[0], dw_c.max[1], dw_c.min[2]]].iter().enumerate()
                    {
                        let c = DVec3::from(ijk.map(|v| f64::from(v) + 0.5));
                        let f =
                            DVec3::from(std::array::from_fn::<f64, 3, _>(|a| 2.0 * c[a] + f64::from(s[a])));
                        let (wc, wf) = (ac.voxel_to_world(c), af.voxel_to_world(f));
                        // Uniform frustums compose per time sample, so
                        // between samples the interpolated planes differ
                        // slightly (see the module docs).
                        let between = name == "frustum uniform" && t != 0.0 && t != 1.0;
                        let tol = if between { 1e-2 } else { 1e-9 } * (1.0 + wf.length());
                        assert!((wc - wf).length() < tol, "{name} {ext:?} t={t} corner {n}: {wc} vs {wf}");
                    }
                    // The coarse data window covers the fine one.
                    for a in 0..3 {
                        assert!(
                            2 * dw_c.min[a] + s[a] <= dw.min[a] && 2 * dw_c.max[a] + s[a] + 1 >= dw.max[a]
                        );
                    }
                }
            }
        }
    }

    fn dense(ext: Box3i, m: Mapping, p: Precision, f: impl Fn(DVec3) -> f64) -> Field {
        let mut d = DenseField::zeros(ext, ext, 1, p).unwrap();
        let probe = Field::new("f", "density", m.clone(), FieldData::Dense(d.clone()));
        let at = probe.mapping_at(0.0);
        for_each_voxel(ext, |ijk| {
            let w = at.voxel_to_world(DVec3::from(ijk.map(|v| f64::from(v) + 0.5)));
            d.set_voxel(ijk, 0, f(w))
        })
        .unwrap();
        Field::new("f", "density", m, FieldData::Dense(d))
    }

    /// World points at least `margin` fine voxels inside the data window.
    fn interior_points(field: &Field, margin: f64, n: u64) -> Vec<DVec3> {
        let dw = field.data_window();
        let at = field.mapping_at(0.0);
        (0..n)
            .map(|i| {
                let v = DVec3::from(std::array::from_fn::<f64, 3, _>(|a| {
                    let (lo, hi) = (f64::from(dw.min[a]) + margin, f64::from(dw.max[a]) + 1.0 - margin);
                    lo + (hi - lo) * rnd(i * 3 + a as u64)
                }));
                at.voxel_to_world(v)
            })
            .collect()
    }

    /// A linear field is reproduced exactly (box filter and trilinear both
    /// keep linear functions) away from the clamped edges: any misplaced
    /// voxel centre would show as slope times offset.
    #[test]
    fn linear_fields_sample_the_same_at_every_level() {
        let m = Mapping::Matrix(MatrixMapping::fixed(rotated(3.0, 0.4, DVec3::new(-1.0, 0.5, 2.0))).unwrap());
        let ext = Box3i::new([1, 0, -2], [32, 23, 13]);
        let slope = DVec3::new(0.7, -1.3, 0.4);
        let fine = dense(ext, m, Precision::F64, |w| 5.0 + slope.dot(w));
        for k in 1..=2 {
            let coarse = coarsen(&fine, k).unwrap();
            for w in interior_points(&fine, 1.5 * f64::from(1u32 << k), 200) {
                let (a, b) = (
                    fine.sample_world(w, 0.0, Interp::Linear)[0],
                    coarse.sample_world(w, 0.0, Interp::Linear)[0],
                );
                assert!((a - b).abs() < 2e-5 * a.abs().max(1.0), "level {k} at {w}: fine {a}, coarse {b}");
            }
        }
    }

    /// f = sin(qx) sin(qy) cos(qz). Per axis, with fine voxel h and n =
    /// 2^k fine voxels per coarse one: the fine trilinear error is at most
    /// h^2/8 |f''|, the box mean of n point samples spaced h differs from
    /// the centre value by at most (n^2 - 1) h^2 / 24 |f''|, and the coarse
    /// trilinear error is at most (n h)^2 / 8 |f''|; |f''| <= q^2 on every
    /// axis. The test asserts the sum of the three over the three axes.
    #[test]
    fn smooth_fields_sample_within_the_stated_tolerance() {
        let h = 0.05;
        let q = 1.1;
        let m = Mapping::Matrix(MatrixMapping::fixed(rotated(h * 64.0, 0.2, DVec3::ZERO)).unwrap());
        let ext = Box3i::from_res([64, 64, 64]);
        let fine = dense(ext, m, Precision::F32, |w| (q * w.x).sin() * (q * w.y).sin() * (q * w.z).cos());
        for k in 1..=2u32 {
            let n = f64::from(1u32 << k);
            let bound = 3.0 * q * q * h * h * (0.125 + (n * n - 1.0) / 24.0 + n * n / 8.0);
            let coarse = coarsen(&fine, k).unwrap();
            let mut worst = 0.0f64;
            for w in interior_points(&fine, 1.5 * n, 400) {
                let a = f64::from(fine.sample_world(w, 0.0, Interp::Linear)[0]);
                let b = f64::from(coarse.sample_world(w, 0.0, Interp::Linear)[0]);
                worst = worst.max((a - b).abs());
            }
            assert!(worst <= bound, "level {k}: error {worst} above the bound {bound}");
            assert!(worst > 0.01 * bound, "level {k}: error {worst} suspiciously small (bound {bound})");
        }
    }

    fn sum(f: &Field, c: usize) -> f64 {
        let mut s = 0.0;
        for_each_voxel(f.data_window(), |ijk| {
            s += f.voxel_f64(ijk, c);
            Ok(())
        })
        .unwrap();
        s
    }

    /// A sparse 64^3 field (blocks of 16^3): a third of the blocks hold
    /// random values, the others are unallocated, some with a non-zero
    /// empty value.
    fn sparse(components: usize, p: Precision) -> Field {
        let ext = Box3i::from_res([64, 64, 64]);
        let mut s = SparseField::new(ext, ext, components, p, 4).unwrap();
        let nv = s.block_voxels() * components;
        for b in 0..s.block_count() {
            let br = s.block_res();
            let bijk = [b as u32 % br[0], (b as u32 / br[0]) % br[1], b as u32 / (br[0] * br[1])];
            match b % 3 {
                0 => {
                    let v: Vec<f64> = (0..nv).map(|i| rnd((b * nv + i) as u64)).collect();
                    s.set_block(bijk, &v).unwrap();
                }
                1 if b % 2 == 1 => s.set_empty_value(bijk, &vec![0.25; components]).unwrap(),
                _ => {}
            }
        }
        Field::new("f", "density", Mapping::world_box(DVec3::ZERO, DVec3::ONE).unwrap(), FieldData::Sparse(s))
    }

    #[test]
    fn the_mean_over_the_bounds_is_preserved() {
        let cases = [
            ("sparse f64", sparse(1, Precision::F64), 1e-12),
            ("sparse vector f32", sparse(3, Precision::F32), 1e-6),
            (
                "dense f32",
                dense(Box3i::from_res([32, 16, 24]), Mapping::Null, Precision::F32, |w| {
                    (w.x * 0.3).sin() + w.y * 0.01
                }),
                1e-6,
            ),
        ];
        for (name, fine, tol) in cases {
            let (lo, hi) = fine.world_bounds(0.0);
            for k in 1..=3 {
                let coarse = coarsen(&fine, k).unwrap();
                assert_eq!(coarse.world_bounds(0.0), (lo, hi), "{name}: bounds at level {k}");
                for c in 0..fine.components() {
                    let (a, b) = (sum(&fine, c), sum(&coarse, c) * f64::from(1u32 << (3 * k)));
                    assert!((a - b).abs() <= tol * a.abs(), "{name} level {k} component {c}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn empty_blocks_stay_empty_and_majorants_bound_the_coarse_samples() {
        let fine = sparse(1, Precision::F32);
        let FieldData::Sparse(fs) = fine.data() else { unreachable!() };
        for k in 1..=3u32 {
            let coarse = coarsen(&fine, k).unwrap();
            let FieldData::Sparse(cs) = coarse.data() else { panic!("level {k} is not sparse") };
            assert_eq!(cs.order(), (4 - k).max(MIN_ORDER));
            // Coarse block b covers original blocks b * 2^m .. (m = levels
            // past MIN_ORDER).
            let merge = 1u32 << (k.saturating_sub(4 - MIN_ORDER));
            let r = cs.block_res();
            for bk in 0..r[2] {
                for bj in 0..r[1] {
                    for bi in 0..r[0] {
                        let ci = cs.block_index([bi, bj, bk]).unwrap();
                        let covered: Vec<usize> = (0..merge.pow(3))
                            .filter_map(|o| {
                                let f = [
                                    bi * merge + o % merge,
                                    bj * merge + (o / merge) % merge,
                                    bk * merge + o / (merge * merge),
                                ];
                                fs.block_index(f)
                            })
                            .collect();
                        let any = covered.iter().any(|&f| fs.is_allocated(f));
                        let empties: Vec<u64> =
                            covered.iter().map(|&f| empty_value(fs, f, 0).to_bits()).collect();
                        let same = empties.windows(2).all(|w| w[0] == w[1]);
                        assert_eq!(cs.is_allocated(ci), any || !same, "level {k} block {ci}");
                        if !cs.is_allocated(ci) {
                            assert_eq!(empty_value(cs, ci, 0).to_bits(), empties[0], "level {k} block {ci}");
                        }
                    }
                }
            }
            // The statistics are the coarse field's: they bound its samples
            // everywhere and are no looser than the fine ones overall.
            let st = coarse.stats();
            let at = coarse.mapping_at(0.0);
            for w in interior_points(&coarse, 0.0, 2000) {
                let v = at.world_to_voxel(w);
                let b = st.block_of_voxel(v.to_array().map(|x| x.floor() as i32)).unwrap();
                let (lo, hi) = st.range(st.block_index(b).unwrap(), 0);
                let x = coarse.sample(v.as_vec3(), Interp::Linear)[0];
                assert!(lo <= x && x <= hi, "level {k}: sample {x} outside [{lo}, {hi}]");
            }
            assert!(st.global_range(0).1 <= fine.stats().global_range(0).1);
        }
    }

    /// The voxel payload shrinks by 8 per level; a sparse field's block
    /// table (a slot, an empty value and the statistics per block) keeps
    /// its size, so it is allowed on top.
    #[test]
    fn memory_of_level_k_is_about_an_eighth_to_the_k() {
        let cases = [
            ("sparse", sparse(1, Precision::F32)),
            ("dense", dense(Box3i::from_res([64, 64, 64]), Mapping::Null, Precision::F32, |w| w.x)),
        ];
        for (name, fine) in cases {
            let m0 = fine.memory_bytes() as f64;
            for k in 1..=2u32 {
                let coarse = coarsen(&fine, k).unwrap();
                let table = match coarse.data() {
                    FieldData::Sparse(s) => {
                        (s.block_count() * (std::mem::size_of::<Option<Box<[f32]>>>() + 4)) as f64
                    }
                    _ => 0.0,
                } + coarse.stats().memory_bytes() as f64;
                let ratio = (coarse.memory_bytes() as f64 - table) / m0 * f64::from(1u32 << (3 * k));
                assert!(
                    (0.9..=1.1).contains(&ratio),
                    "{name} level {k}: memory {ratio} x 8^-k (+ {table} B of tables)"
                );
            }
        }
    }

    /// MAC: each coarse face is the mean of its four fine faces, so the net
    /// flux out of a coarse cell equals the net flux out of its eight fine
    /// cells (and a divergence-free field stays divergence-free).
    #[test]
    fn mac_fields_keep_the_flux() {
        let dw = Box3i::from_res([8, 6, 10]);
        let mut m = MacField::zeros(dw, dw, Precision::F64).unwrap();
        for c in 0..3 {
            let mut faces = dw;
            faces.max[c] += 1;
            let mut i = 0;
            for_each_voxel(faces, |ijk| {
                i += 1;
                m.set_face(c, ijk, rnd(i * 7 + c as u64) - 0.5)
            })
            .unwrap();
        }
        let fine = Field::new("v", "vel", Mapping::Null, FieldData::Mac(m));
        let coarse = halve(&fine).unwrap();
        let (FieldData::Mac(fm), FieldData::Mac(cm)) = (fine.data(), coarse.data()) else { unreachable!() };
        let flux = |mac: &MacField, ijk: [i32; 3], area: f64| {
            (0..3)
                .map(|c| {
                    let mut hi = ijk;
                    hi[c] += 1;
                    (mac.face_f64(c, hi) - mac.face_f64(c, ijk)) * area
                })
                .sum::<f64>()
        };
        for_each_voxel(coarse.data_window(), |ijk| {
            let mut fine_sum = 0.0;
            for o in 0..8 {
                let f = [2 * ijk[0] + (o & 1), 2 * ijk[1] + ((o >> 1) & 1), 2 * ijk[2] + (o >> 2)];
                fine_sum += flux(fm, f, 1.0);
            }
            let c = flux(cm, ijk, 4.0);
            assert!((c - fine_sum).abs() < 1e-12, "cell {ijk:?}: {c} vs {fine_sum}");
            Ok(())
        })
        .unwrap();
    }
}
