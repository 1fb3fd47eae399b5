//! The real Field3D files in `shared/reference/field3d/` (written by Field3D
//! 1.1.1) reproduce the sums and voxel values in their README.

use std::path::PathBuf;

use nimbus_runtime::field::{FieldKind, Mapping, Precision};
use nimbus_runtime::io::{self, Format};

/// `shared/reference/field3d/<name>`, found from the nearest ancestor of the
/// crate that has `shared/` (worktrees and the main checkout sit at
/// different depths).
fn reference(name: &str) -> PathBuf {
    nimbus_tests::reference("field3d").join(name)
}

/// Sum of every voxel of the data window in f64.
fn sum(f: &nimbus_runtime::field::Field) -> f64 {
    let dw = f.data_window();
    let mut s = 0.0;
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                s += f.voxel_f64([i, j, k], 0);
            }
        }
    }
    s
}

#[test]
fn reference_files_reproduce_their_sums() {
    // README sums are printed to 4 decimals: tolerance 1e-4 absolute (plus
    // rounding of the last printed digit).
    let cases = [
        ("dense_float.f3d", FieldKind::Dense, Precision::F32, 28110.1076, Some(0.9988556)),
        ("sparse_float.f3d", FieldKind::Sparse, Precision::F32, 28110.1076, Some(0.9988556)),
        ("dense_half.f3d", FieldKind::Dense, Precision::F16, 28109.9414, None),
        ("sparse_half.f3d", FieldKind::Sparse, Precision::F16, 28109.9414, None),
    ];
    for (name, kind, precision, want_sum, want_voxel) in cases {
        let file = io::open(reference(name)).unwrap();
        assert_eq!(file.format(), Format::Field3d);
        assert_eq!(file.fields().len(), 1, "{name}");
        let d = &file.fields()[0];
        assert_eq!((d.name.as_str(), d.attribute.as_str()), ("sphere", "density"), "{name}");
        assert_eq!((d.kind, d.precision, d.components), (kind, precision, 1), "{name}");
        assert_eq!(d.data_window.max, [63, 63, 63]);
        assert!(matches!(d.mapping, Mapping::Matrix(_)));
        if kind == FieldKind::Sparse {
            assert_eq!(d.block_order, Some(4));
            assert_eq!(d.active_voxels, 56 * 4096, "{name}: 56 of 64 blocks allocated");
        }
        let f = file.load("density").unwrap();
        let s = sum(&f);
        println!("{name}: sum {s:.6}");
        assert!((s - want_sum).abs() < 1.5e-4, "{name}: sum {s} != {want_sum}");
        if let Some(v) = want_voxel {
            let got = f.voxel_f64([32, 32, 32], 0);
            assert!((got - v).abs() < 1e-7, "{name}: voxel {got} != {v}");
        }
    }
}

#[test]
fn dense_and_sparse_reference_files_hold_the_same_voxels() {
    for (a, b) in [("dense_float.f3d", "sparse_float.f3d"), ("dense_half.f3d", "sparse_half.f3d")] {
        let fa = io::open(reference(a)).unwrap().load("density").unwrap();
        let fb = io::open(reference(b)).unwrap().load("density").unwrap();
        for k in 0..64 {
            for j in 0..64 {
                for i in 0..64 {
                    assert_eq!(
                        fa.voxel_f64([i, j, k], 0).to_bits(),
                        fb.voxel_f64([i, j, k], 0).to_bits(),
                        "{a} vs {b} at {i},{j},{k}"
                    );
                }
            }
        }
    }
}

#[test]
fn reference_mapping_places_the_field_in_minus_one_to_one() {
    // The files' matrix is scale 2, translate -1: local [0,1] -> world [-1,1].
    let file = io::open(reference("dense_float.f3d")).unwrap();
    let f = file.load("sphere:density").unwrap();
    let (lo, hi) = f.world_bounds(0.0);
    for a in 0..3 {
        assert!((lo[a] + 1.0).abs() < 1e-12 && (hi[a] - 1.0).abs() < 1e-12, "{lo:?} {hi:?}");
    }
    // The world point at voxel (32,32,32)'s centre samples that voxel.
    let m = f.mapping_at(0.0);
    let w = m.voxel_to_world(glam::DVec3::splat(32.5));
    let v = f.sample_world(w, 0.0, Default::default());
    assert!((f64::from(v[0]) - f.voxel_f64([32, 32, 32], 0)).abs() < 1e-6);
}
