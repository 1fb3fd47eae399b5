//! Helpers shared by the field / file tests: deterministic pseudo-random
//! values, mappings and fields of every kind.

#![allow(dead_code)]

use glam::{DMat4, DQuat, DVec3};
use half::f16;
use nimbus_runtime::field::{
    Box3i, DenseField, Field, FieldData, FrustumMapping, MacField, Mapping, MatrixMapping, MetaValue,
    Metadata, Precision, SparseField, ZDistribution,
};

/// The tests' deterministic generator.
pub use nimbus_tests::SplitMix64 as Rng;
pub use nimbus_tests::reference;

/// A value exactly representable in `p` (so round trips compare bits).
pub fn value_for(rng: &mut Rng, p: Precision) -> f64 {
    let v = rng.range(-4.0, 4.0);
    match p {
        Precision::F16 => f16::from_f64(v).to_f64(),
        Precision::F32 => f64::from(v as f32),
        Precision::F64 => v,
    }
}

/// A camera at `eye` looking at the origin, with a perspective frustum.
pub fn frustum_sample(eye: DVec3, near: f64, far: f64) -> (DMat4, DMat4) {
    let fwd = (-eye).normalize();
    let right = fwd.cross(DVec3::Y).normalize();
    let up = right.cross(fwd);
    // The camera looks down -Z.
    let cam_to_world =
        DMat4::from_cols(right.extend(0.0), up.extend(0.0), (-fwd).extend(0.0), eye.extend(1.0));
    // Right-handed perspective mapping depth near..far to screen z 0..1:
    // Field3D's screen space.
    let (fy, aspect) = (1.0 / (0.4f64).tan(), 1.3);
    let cam_to_screen = DMat4::from_cols(
        glam::DVec4::new(fy / aspect, 0.0, 0.0, 0.0),
        glam::DVec4::new(0.0, fy, 0.0, 0.0),
        glam::DVec4::new(0.0, 0.0, far / (near - far), -1.0),
        glam::DVec4::new(0.0, 0.0, near * far / (near - far), 0.0),
    );
    (cam_to_world * cam_to_screen.inverse(), cam_to_world)
}

/// The five mapping variants used across tests.
pub fn mappings() -> Vec<(&'static str, Mapping)> {
    let m0 = DMat4::from_scale_rotation_translation(
        DVec3::new(2.0, 3.0, 1.5),
        DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 1.1),
        DVec3::new(-1.0, 0.5, 2.0),
    );
    let m1 = DMat4::from_scale_rotation_translation(
        DVec3::new(2.5, 3.0, 1.0),
        DQuat::from_euler(glam::EulerRot::XYZ, 0.1, -0.2, 0.9),
        DVec3::new(1.0, 0.0, 2.5),
    );
    let m2 = DMat4::from_translation(DVec3::new(0.0, 4.0, 0.0)) * m1;
    let (s0, c0) = frustum_sample(DVec3::new(0.0, 1.0, 10.0), 2.0, 20.0);
    let (s1, c1) = frustum_sample(DVec3::new(1.5, 1.0, 9.0), 2.5, 18.0);
    vec![
        ("null", Mapping::Null),
        ("matrix", Mapping::Matrix(MatrixMapping::fixed(m0).unwrap())),
        (
            "matrix_motion",
            Mapping::Matrix(MatrixMapping::new(vec![(0.0, m0), (0.5, m1), (1.0, m2)]).unwrap()),
        ),
        (
            "frustum_perspective",
            Mapping::Frustum(
                FrustumMapping::new(vec![(0.0, s0, c0), (1.0, s1, c1)], ZDistribution::Perspective).unwrap(),
            ),
        ),
        (
            "frustum_uniform",
            Mapping::Frustum(
                FrustumMapping::new(vec![(0.0, s0, c0), (1.0, s1, c1)], ZDistribution::Uniform).unwrap(),
            ),
        ),
    ]
}

pub const EXTENTS: Box3i = Box3i { min: [-2, 0, 1], max: [21, 17, 19] };
/// Not a multiple of the block size, offset from the extents.
pub const DATA_WINDOW: Box3i = Box3i { min: [-1, 0, 2], max: [19, 17, 20] };

/// A dense field of random representable values.
pub fn dense(p: Precision, comps: usize, seed: u64) -> FieldData {
    let mut rng = Rng(seed);
    let mut d = DenseField::zeros(EXTENTS, DATA_WINDOW, comps, p).unwrap();
    let dw = DATA_WINDOW;
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                for c in 0..comps {
                    d.set_voxel([i, j, k], c, value_for(&mut rng, p)).unwrap();
                }
            }
        }
    }
    FieldData::Dense(d)
}

/// A sparse field (order 3) with about half its blocks allocated and
/// non-zero empty values in the others.
pub fn sparse(p: Precision, comps: usize, seed: u64) -> FieldData {
    let mut rng = Rng(seed);
    let mut s = SparseField::new(EXTENTS, DATA_WINDOW, comps, p, 3).unwrap();
    let res = s.block_res();
    for bk in 0..res[2] {
        for bj in 0..res[1] {
            for bi in 0..res[0] {
                let empty: Vec<f64> = (0..comps).map(|_| value_for(&mut rng, p)).collect();
                s.set_empty_value([bi, bj, bk], &empty).unwrap();
            }
        }
    }
    let dw = DATA_WINDOW;
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                let b = [(i - dw.min[0]) >> 3, (j - dw.min[1]) >> 3, (k - dw.min[2]) >> 3];
                if (b[0] + b[1] + b[2]) % 2 == 0 {
                    for c in 0..comps {
                        s.set_voxel([i, j, k], c, value_for(&mut rng, p)).unwrap();
                    }
                }
            }
        }
    }
    FieldData::Sparse(s)
}

pub fn mac(p: Precision, seed: u64) -> FieldData {
    let mut rng = Rng(seed);
    let mut m = MacField::zeros(EXTENTS, DATA_WINDOW, p).unwrap();
    let dw = DATA_WINDOW;
    for c in 0..3 {
        let mut hi = dw.max;
        hi[c] += 1;
        for k in dw.min[2]..=hi[2] {
            for j in dw.min[1]..=hi[1] {
                for i in dw.min[0]..=hi[0] {
                    m.set_face(c, [i, j, k], value_for(&mut rng, p)).unwrap();
                }
            }
        }
    }
    FieldData::Mac(m)
}

pub fn metadata() -> Metadata {
    let mut md = Metadata::new();
    md.insert("frame".into(), MetaValue::Int(42));
    md.insert("scale".into(), MetaValue::Float(0.25));
    md.insert("source".into(), MetaValue::Str("round trip".into()));
    md.insert("res_hint".into(), MetaValue::VecInt([1, 2, 3]));
    md.insert("wind".into(), MetaValue::VecFloat([0.5, -1.0, 2.0]));
    md
}

/// Every (label, data) combination of kind x precision x components.
pub fn all_data() -> Vec<(String, FieldData)> {
    let mut out = Vec::new();
    let mut seed = 1;
    for p in [Precision::F16, Precision::F32, Precision::F64] {
        for comps in [1, 3] {
            out.push((format!("dense_{}_{comps}", p.name()), dense(p, comps, seed)));
            seed += 1;
            out.push((format!("sparse_{}_{comps}", p.name()), sparse(p, comps, seed)));
            seed += 1;
        }
        out.push((format!("mac_{}", p.name()), mac(p, seed)));
        seed += 1;
    }
    out
}

/// Asserts two fields are equal bit for bit: layout, windows, mapping,
/// metadata, every stored value (sparse: allocation and empty values too).
pub fn assert_bit_equal(a: &Field, b: &Field, what: &str) {
    assert_eq!((&a.name, &a.attribute), (&b.name, &b.attribute), "{what}");
    assert_eq!(a.kind(), b.kind(), "{what}");
    assert_eq!(a.precision(), b.precision(), "{what}");
    assert_eq!(a.components(), b.components(), "{what}");
    assert_eq!(a.extents(), b.extents(), "{what}");
    assert_eq!(a.data_window(), b.data_window(), "{what}");
    assert_eq!(a.mapping, b.mapping, "{what}: mapping");
    assert_eq!(a.metadata, b.metadata, "{what}: metadata");
    match (a.data(), b.data()) {
        (FieldData::Dense(x), FieldData::Dense(y)) => {
            assert!(x.voxels().bit_eq(y.voxels()), "{what}: dense voxels differ")
        }
        (FieldData::Mac(x), FieldData::Mac(y)) => {
            for c in 0..3 {
                assert!(x.component(c).bit_eq(y.component(c)), "{what}: MAC component {c}");
            }
        }
        (FieldData::Sparse(x), FieldData::Sparse(y)) => {
            assert_eq!(x.order(), y.order(), "{what}");
            assert_eq!(x.block_count(), y.block_count(), "{what}");
            for bi in 0..x.block_count() {
                assert_eq!(x.is_allocated(bi), y.is_allocated(bi), "{what}: block {bi}");
            }
            let dw = a.data_window();
            for k in dw.min[2]..=dw.max[2] {
                for j in dw.min[1]..=dw.max[1] {
                    for i in dw.min[0]..=dw.max[0] {
                        for c in 0..a.components() {
                            assert_eq!(
                                x.voxel_f64([i, j, k], c).to_bits(),
                                y.voxel_f64([i, j, k], c).to_bits(),
                                "{what}: voxel {i},{j},{k}.{c}"
                            );
                        }
                    }
                }
            }
            // Empty values of unallocated blocks.
            let res = x.block_res();
            for bk in 0..res[2] {
                for bj in 0..res[1] {
                    for bi in 0..res[0] {
                        let idx = x.block_index([bi, bj, bk]).unwrap();
                        if !x.is_allocated(idx) {
                            let ijk = [
                                dw.min[0] + (bi as i32) * 8,
                                dw.min[1] + (bj as i32) * 8,
                                dw.min[2] + (bk as i32) * 8,
                            ];
                            for c in 0..a.components() {
                                assert_eq!(
                                    x.voxel_f64(ijk, c).to_bits(),
                                    y.voxel_f64(ijk, c).to_bits(),
                                    "{what}: empty value of block {bi},{bj},{bk}"
                                );
                            }
                        }
                    }
                }
            }
        }
        _ => panic!("{what}: layouts differ"),
    }
}

/// A dense 8^3 scalar field of constant `value`, field `name`, attribute
/// `attr`, filling the world box `[-half, half]^3`.
pub fn constant_cube(name: &str, attr: &str, half: f64, value: f64) -> Field {
    let b = Box3i::from_res([8, 8, 8]);
    let mut d = DenseField::zeros(b, b, 1, Precision::F32).unwrap();
    for k in 0..8 {
        for j in 0..8 {
            for i in 0..8 {
                d.set_voxel([i, j, k], 0, value).unwrap();
            }
        }
    }
    let m = Mapping::world_box(DVec3::splat(-half), DVec3::splat(half)).unwrap();
    Field::new(name, attr, m, FieldData::Dense(d))
}
