//! Sampling and mapping: trilinear reproduces linear fields exactly (dense
//! and sparse, across block borders), nearest picks the containing voxel,
//! MAC components sample on their staggered grids, block stats bound every
//! sample, and world <-> voxel round trips for every mapping at several times.

#![allow(clippy::needless_range_loop)]

use crate::field_common;

use field_common::*;
use glam::{DVec3, Vec3};
use nimbus_runtime::field::{
    Box3i, DenseField, Field, FieldData, Interp, MacField, Mapping, Precision, SparseField,
};

/// The linear function sampled: f(p) = 0.5 + 0.25 x - 0.125 y + 0.0625 z
/// (voxel-space p), per component scaled by (c + 1).
fn linear(p: [f64; 3], c: usize) -> f64 {
    (0.5 + 0.25 * p[0] - 0.125 * p[1] + 0.0625 * p[2]) * (c as f64 + 1.0)
}

fn centre(ijk: [i32; 3]) -> [f64; 3] {
    ijk.map(|v| f64::from(v) + 0.5)
}

const DW: Box3i = Box3i { min: [-3, 2, 5], max: [36, 33, 40] };

fn linear_dense(comps: usize) -> Field {
    let mut d = DenseField::zeros(DW, DW, comps, Precision::F64).unwrap();
    for k in DW.min[2]..=DW.max[2] {
        for j in DW.min[1]..=DW.max[1] {
            for i in DW.min[0]..=DW.max[0] {
                for c in 0..comps {
                    d.set_voxel([i, j, k], c, linear(centre([i, j, k]), c)).unwrap();
                }
            }
        }
    }
    Field::new("f", "v", Mapping::Null, FieldData::Dense(d))
}

fn linear_sparse(comps: usize) -> Field {
    let mut s = SparseField::new(DW, DW, comps, Precision::F64, 4).unwrap();
    for k in DW.min[2]..=DW.max[2] {
        for j in DW.min[1]..=DW.max[1] {
            for i in DW.min[0]..=DW.max[0] {
                for c in 0..comps {
                    s.set_voxel([i, j, k], c, linear(centre([i, j, k]), c)).unwrap();
                }
            }
        }
    }
    Field::new("f", "v", Mapping::Null, FieldData::Sparse(s))
}

#[test]
fn trilinear_reproduces_linear_fields_dense_and_sparse() {
    let mut rng = Rng(7);
    for comps in [1, 3] {
        for f in [linear_dense(comps), linear_sparse(comps)] {
            // Points between the first and last voxel centres (no clamping),
            // many of them straddling 16-voxel block borders.
            for n in 0..4000 {
                let p = if n % 4 == 0 {
                    // Exactly around a block border (x = 13 = -3 + 16).
                    [13.0 + rng.range(-0.9, 0.9), rng.range(3.0, 33.0), rng.range(6.0, 40.0)]
                } else {
                    [0, 1, 2].map(|a| rng.range(f64::from(DW.min[a]) + 0.5, f64::from(DW.max[a]) + 0.5))
                };
                let got = f.sample(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32), Interp::Linear);
                let pf = [p[0] as f32, p[1] as f32, p[2] as f32].map(f64::from);
                for c in 0..comps {
                    let want = linear(pf, c);
                    // f32 arithmetic on values up to ~30: 1e-5 relative.
                    assert!(
                        (f64::from(got[c]) - want).abs() <= 1e-5 * want.abs().max(1.0),
                        "{:?} comps {comps} at {p:?}.{c}: {} vs {want}",
                        f.kind(),
                        got[c]
                    );
                }
            }
        }
    }
}

#[test]
fn sampling_clamps_to_the_data_window_edge() {
    let f = linear_dense(1);
    // Far outside on -x: the value of the first voxel column (clamp to edge).
    let got = f.sample(Vec3::new(-100.0, 10.5, 20.5), Interp::Linear)[0];
    let want = linear([-2.5, 10.5, 20.5], 0);
    assert!((f64::from(got) - want).abs() < 1e-5, "{got} vs {want}");
    // NaN and infinite positions clamp instead of wrapping or panicking.
    let v = f.sample(Vec3::new(f32::NAN, f32::INFINITY, f32::NEG_INFINITY), Interp::Linear)[0];
    assert!(v.is_finite());
}

#[test]
fn nearest_returns_the_containing_voxel() {
    let f = linear_sparse(3);
    let mut rng = Rng(11);
    for _ in 0..2000 {
        let p = [0, 1, 2].map(|a| rng.range(f64::from(DW.min[a]), f64::from(DW.max[a]) + 1.0));
        let ijk = p.map(|v| v.floor() as i32);
        let got = f.sample(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32), Interp::Nearest);
        // f32 rounding of p can move it across a voxel face only when p is
        // within an ulp of the face; skip those.
        if p.iter().any(|v| (v - v.round()).abs() < 1e-4) {
            continue;
        }
        for c in 0..3 {
            assert_eq!(f64::from(got[c]), linear(centre(ijk), c) as f32 as f64);
        }
    }
}

#[test]
fn unallocated_sparse_blocks_read_their_empty_value_and_allocate_nothing() {
    let dw = Box3i::from_res([64, 64, 64]);
    let mut s = SparseField::new(dw, dw, 1, Precision::F32, 4).unwrap();
    s.set_empty_value([1, 2, 3], &[0.75]).unwrap();
    assert_eq!(s.allocated_blocks(), 0);
    // Inside block (1,2,3), away from its faces, the sample is the empty value.
    let got = s.sample(Vec3::new(24.0, 40.0, 56.0), Interp::Linear)[0];
    assert_eq!(got, 0.75);
    // Halfway between the block's last voxel centre and the neighbour's first.
    let got = s.sample(Vec3::new(32.0, 40.0, 56.0), Interp::Linear)[0];
    assert_eq!(got, 0.375);
    assert_eq!(s.active_voxels(), 0);
    // Memory: the block table and empty values only (64 blocks).
    assert!(s.memory_bytes() < 64 * 32 + 256, "{}", s.memory_bytes());
}

#[test]
fn mac_components_sample_on_their_staggered_grids() {
    // u = x on the x faces, v = 2y on the y faces, w = -3z on the z faces,
    // with face positions (i, j + .5, k + .5) etc.: each component is linear
    // in its own coordinate, so trilinear on the right grid is exact, and a
    // cell centre reads the mean of its two faces.
    let dw = Box3i::new([0, -2, 3], [9, 11, 14]);
    let mut m = MacField::zeros(dw, dw, Precision::F32).unwrap();
    let fval = |c: usize, pos: [f64; 3]| [1.0, 2.0, -3.0][c] * pos[c];
    for c in 0..3 {
        let mut hi = dw.max;
        hi[c] += 1;
        for k in dw.min[2]..=hi[2] {
            for j in dw.min[1]..=hi[1] {
                for i in dw.min[0]..=hi[0] {
                    let mut pos = centre([i, j, k]);
                    pos[c] -= 0.5;
                    m.set_face(c, [i, j, k], fval(c, pos)).unwrap();
                }
            }
        }
    }
    let f = Field::new("vel", "v", Mapping::Null, FieldData::Mac(m));
    let mut rng = Rng(5);
    for _ in 0..2000 {
        let p = [0, 1, 2].map(|a| rng.range(f64::from(dw.min[a]) + 0.5, f64::from(dw.max[a]) + 0.5));
        let got = f.sample(Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32), Interp::Linear);
        let pf = p.map(|v| f64::from(v as f32));
        for c in 0..3 {
            let want = fval(c, pf);
            assert!((f64::from(got[c]) - want).abs() < 1e-4, "{c} at {p:?}: {} vs {want}", got[c]);
        }
    }
    // If the staggering were ignored (samples at cell centres), u at x = 3.0
    // would read 2.5; the staggered grid gives exactly 3.
    let u = f.sample(Vec3::new(3.0, 4.5, 6.5), Interp::Linear)[0];
    assert_eq!(u, 3.0);
    // Cell centre value = mean of the two faces.
    assert_eq!(f.voxel_f64([3, 4, 6], 0), 3.5);
}

#[test]
fn block_stats_bound_every_sample() {
    for (label, data) in all_data() {
        let f = Field::new("f", "v", Mapping::Null, data);
        let st = f.stats();
        let dw = f.data_window();
        let mut rng = Rng(3);
        let mut hit_bounds = 0;
        for _ in 0..3000 {
            let p = [0, 1, 2].map(|a| rng.range(f64::from(dw.min[a]), f64::from(dw.max[a]) + 1.0) as f32);
            let ijk = p.map(|v| v.floor() as i32);
            let b = st.block_of_voxel(ijk).unwrap();
            let bi = st.block_index(b).unwrap();
            for interp in [Interp::Linear, Interp::Nearest] {
                let v = f.sample(Vec3::from_array(p), interp);
                let comps = f.components();
                for c in 0..comps {
                    let (lo, hi) = st.range(bi, c);
                    assert!(
                        lo <= v[c] && v[c] <= hi,
                        "{label} block {b:?} ch {c}: {} not in [{lo}, {hi}]",
                        v[c]
                    );
                    if (v[c] - hi).abs() < 0.1 * (hi - lo) {
                        hit_bounds += 1;
                    }
                }
                if comps == 3 {
                    let len = Vec3::new(v[0], v[1], v[2]).length();
                    let (lo, hi) = st.range(bi, 3);
                    assert!(
                        lo <= len && len <= hi * (1.0 + 1e-6),
                        "{label}: length {len} not in [{lo}, {hi}]"
                    );
                }
            }
        }
        // The bounds are not vacuous: samples come near the upper bound.
        assert!(hit_bounds > 0, "{label}: bounds never approached");
        let (glo, ghi) = st.global_range(0);
        assert!(glo.is_finite() && ghi.is_finite() && glo < ghi, "{label}");
        assert!(ghi <= 4.0 * 1.0001 && glo >= -4.0 * 1.0001, "{label}: [{glo}, {ghi}] wider than the data");
    }
}

#[test]
fn world_voxel_round_trips_for_every_mapping_and_time() {
    let mut rng = Rng(99);
    for (name, mapping) in mappings() {
        for &t in &[0.0, 0.25, 0.5, 0.8, 1.0, -1.0, 2.0] {
            let m = mapping.at(t, EXTENTS);
            for _ in 0..500 {
                let v = DVec3::new(rng.range(-2.0, 22.0), rng.range(0.0, 18.0), rng.range(1.0, 20.0));
                let w = m.voxel_to_world(v);
                let back = m.world_to_voxel(w);
                let err = (back - v).length() / v.length().max(1.0);
                assert!(err < 1e-5, "{name} t={t}: {v} -> {w} -> {back}");
                let l = m.voxel_to_local(v);
                assert!((m.local_to_voxel(l) - v).length() < 1e-9);
                assert!(
                    (m.world_to_local(m.local_to_world(l)) - l).length() < 1e-6 * l.length().max(1.0),
                    "{name}"
                );
                if let Some(mat) = m.world_to_voxel_matrix() {
                    let p = mat * w.extend(1.0);
                    let pv = p.truncate() / p.w;
                    assert!(
                        (pv - v).length() < 1e-6 * v.length().max(1.0),
                        "{name}: matrix form {pv} vs {v}"
                    );
                }
            }
        }
    }
}

#[test]
fn mappings_follow_field3d_conventions() {
    let maps = mappings();
    // Matrix: local (0,0,0) -> the translation; local = (voxel - min) / res.
    let Mapping::Matrix(mm) = &maps[1].1 else { panic!() };
    let m = maps[1].1.at(0.0, EXTENTS);
    let origin = m.voxel_to_world(DVec3::new(-2.0, 0.0, 1.0));
    assert!((origin - mm.local_to_world(0.0).w_axis.truncate()).length() < 1e-12);
    // Motion: halfway between samples 0.5 and 1.0 is the element-wise mean.
    let Mapping::Matrix(mot) = &maps[2].1 else { panic!() };
    let s = mot.samples();
    let mid = (s[1].1 + s[2].1) * 0.5;
    assert!(mot.local_to_world(0.75).abs_diff_eq(mid, 1e-12));
    // Clamped outside the sample range.
    assert_eq!(mot.local_to_world(-5.0), s[0].1);
    assert_eq!(mot.local_to_world(7.0), s[2].1);
    // Frustum: local z = 0 is the near plane, 1 the far plane, for both z
    // distributions; the centre of the screen lies on the camera's -Z axis.
    for (name, mapping) in &maps[3..] {
        let m = mapping.at(0.0, EXTENTS);
        let eye = DVec3::new(0.0, 1.0, 10.0);
        let fwd = (-eye).normalize();
        for (lz, depth) in [(0.0, 2.0), (1.0, 20.0)] {
            let w = m.local_to_world(DVec3::new(0.5, 0.5, lz));
            assert!(((w - eye).length() - depth).abs() < 1e-9, "{name}: {w}");
            assert!(((w - eye).normalize() - fwd).length() < 1e-9, "{name}");
        }
        // Uniform: local z 0.5 is at depth 11 (linear in depth). Perspective:
        // screen z 0.5 of a [0, 1] depth projection is at depth
        // near * far / (far - z (far - near)) = 40 / 11.
        let w = m.local_to_world(DVec3::new(0.5, 0.5, 0.5));
        let d = (w - eye).length();
        let want = if *name == "frustum_uniform" { 11.0 } else { 40.0 / 11.0 };
        assert!((d - want).abs() < 1e-9, "{name}: depth {d} vs {want}");
        // Screen x = +1 (local x = 1) lies to the camera's right.
        let right = fwd.cross(DVec3::Y).normalize();
        let w = m.local_to_world(DVec3::new(1.0, 0.5, 0.0));
        assert!((w - eye).dot(right) > 0.0, "{name}");
    }
}

#[test]
fn voxel_to_world_constructor_matches_the_given_matrix() {
    use nimbus_runtime::field::MatrixMapping;
    let v2w = glam::DMat4::from_scale_rotation_translation(
        DVec3::new(0.1, 0.2, 0.3),
        glam::DQuat::from_rotation_y(0.7),
        DVec3::new(5.0, -1.0, 2.0),
    );
    let m = Mapping::Matrix(MatrixMapping::from_voxel_to_world(v2w, EXTENTS).unwrap());
    let at = m.at(0.3, EXTENTS);
    let mut rng = Rng(4);
    for _ in 0..100 {
        let v = DVec3::new(rng.range(-5.0, 30.0), rng.range(-5.0, 30.0), rng.range(-5.0, 30.0));
        assert!((at.voxel_to_world(v) - v2w.transform_point3(v)).length() < 1e-9);
    }
}

#[test]
fn boxes_whose_offsets_overflow_i32_are_refused() {
    // A long thin box within the voxel cap but wider than i32 offsets.
    let b = Box3i::new([i32::MIN, 0, 0], [i32::MAX - 1, 0, 0]);
    assert!(b.size().unwrap_err().0.contains("too large"));
    assert!(DenseField::zeros(b, b, 1, Precision::F16).is_err());
    assert!(SparseField::new(b, b, 1, Precision::F16, 4).is_err());
    let edge = Box3i::new([0, 0, 0], [3, 3, i32::MAX]);
    assert!(MacField::zeros(edge, edge, Precision::F32).is_err());
}
