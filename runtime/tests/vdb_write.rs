//! The OpenVDB writer (`io::vdb::{encode, write}`) read back by Nimbus's own
//! reader through `io::open`: every voxel of the data window bit for bit,
//! `sample_world` equal at random world points, names, metadata, options,
//! determinism and errors.
//!
//! Sampling is compared where both fields read only written voxels: VDB has
//! no clamp-to-edge (outside its voxels a grid holds its background) while a
//! field clamps to its data window, so fields with non-background border
//! voxels are compared between the border voxels' centres, and fields whose
//! border is background everywhere.

use crate::field_common;

use field_common::{DATA_WINDOW, EXTENTS, Rng, all_data, mappings, metadata, value_for};
use glam::{DMat4, DQuat, DVec3};
use half::f16;
use nimbus_runtime::field::{
    Box3i, DenseField, Field, FieldData, Interp, Mapping, MatrixMapping, MetaValue, Precision, SparseField,
    Voxels,
};
use nimbus_runtime::io::vdb::{self, VdbFile, WriteCodec, WriteOptions};
use nimbus_runtime::io::{self, Format};
use std::path::PathBuf;

fn tmp(name: &str) -> PathBuf {
    nimbus_tests::scratch_dir("vdb-write").join(name)
}

/// Rotation, non-cubic scale and translation.
fn affine() -> Mapping {
    let m = DMat4::from_scale_rotation_translation(
        DVec3::new(2.0, 3.0, 1.5),
        DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -0.5, 1.1),
        DVec3::new(-1.0, 0.5, 2.0),
    );
    Mapping::Matrix(MatrixMapping::fixed(m).unwrap())
}

/// Writes `fields` to a file and opens it with `io::open`.
fn round_trip(name: &str, fields: &[&Field], options: &WriteOptions) -> io::VolumeFile {
    let path = tmp(name);
    vdb::write_with(&path, fields, options).unwrap_or_else(|e| panic!("{name}: {e}"));
    let file = io::open(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(file.format(), Format::Vdb);
    assert_eq!(file.fields().len(), fields.len(), "{name}");
    file
}

/// Every voxel of `a`'s data window has the same bits in `b`.
fn assert_voxels_equal(a: &Field, b: &Field, what: &str) {
    let dw = a.data_window();
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                for c in 0..a.components() {
                    let (x, y) = (a.voxel_f64([i, j, k], c), b.voxel_f64([i, j, k], c));
                    assert_eq!(x.to_bits(), y.to_bits(), "{what}: voxel {i},{j},{k}.{c}: {x} vs {y}");
                }
            }
        }
    }
}

/// `sample_world` agrees at `n` random points of the voxel-space box
/// `lo..hi` (mapped to the world by `a`).
fn assert_samples_equal(a: &Field, b: &Field, lo: DVec3, hi: DVec3, n: usize, what: &str) {
    let mut rng = Rng(7);
    let m = a.mapping_at(0.0);
    // The largest magnitude, to scale the tolerance (rounding of the composed
    // matrices moves points by ~1e-13 voxels).
    let mut big = 0.0f64;
    let dw = a.data_window();
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                for c in 0..a.components() {
                    big = big.max(a.voxel_f64([i, j, k], c).abs());
                }
            }
        }
    }
    for s in 0..n {
        let v = DVec3::new(rng.range(lo.x, hi.x), rng.range(lo.y, hi.y), rng.range(lo.z, hi.z));
        let w = m.voxel_to_world(v);
        for interp in [Interp::Linear, Interp::Nearest] {
            let (x, y) = (a.sample_world(w, 0.0, interp), b.sample_world(w, 0.0, interp));
            for c in 0..3 {
                let tol = if interp == Interp::Linear { 1e-5 * big.max(1.0) } else { 0.0 };
                // Nearest lookups may pick the other voxel only exactly on a
                // boundary, which random points do not hit.
                assert!(
                    (f64::from(x[c]) - f64::from(y[c])).abs() <= tol,
                    "{what}: sample {s} at voxel {v} ({interp:?}): {x:?} vs {y:?}"
                );
            }
        }
    }
}

/// Between the data window's border voxel centres.
fn interior(f: &Field) -> (DVec3, DVec3) {
    let dw = f.data_window();
    (DVec3::from(dw.min.map(|v| f64::from(v) + 0.5)), DVec3::from(dw.max.map(|v| f64::from(v) + 0.5)))
}

/// Every dense and sparse layout, precision and component count of the
/// shared test fields (data window offset from the extents, not a multiple
/// of 8; sparse blocks with random empty values), under a rotated,
/// non-uniformly scaled, translated matrix mapping and the null mapping.
#[test]
fn every_layout_and_precision_round_trips() {
    for (mname, mapping) in mappings().into_iter().filter(|(n, _)| *n == "matrix" || *n == "null") {
        for (label, data) in all_data().into_iter().filter(|(l, _)| !l.starts_with("mac")) {
            let what = format!("{label} under {mname}");
            let f = Field::new("smoke", "density", mapping.clone(), data).with_metadata(metadata());
            let file = round_trip(&format!("{label}_{mname}.vdb"), &[&f], &WriteOptions::default());
            let d = &file.fields()[0];
            assert_eq!((d.name.as_str(), d.attribute.as_str()), ("density", "density"), "{what}");
            assert_eq!(d.precision, f.precision(), "{what}");
            assert_eq!(d.components, f.components(), "{what}");
            let g = file.load_index(0).unwrap();
            assert_voxels_equal(&f, &g, &what);
            let (lo, hi) = interior(&f);
            assert_samples_equal(&f, &g, lo, hi, 300, &what);
            // The field's metadata comes back, with the field name beside it.
            for (k, v) in &metadata() {
                assert_eq!(g.metadata.get(k), Some(v), "{what}: metadata {k}");
            }
            assert_eq!(g.metadata.get("nimbus_field_name"), Some(&MetaValue::Str("smoke".into())), "{what}");
            let want_class = if f.components() == 1 { "fog volume" } else { "unknown" };
            assert_eq!(g.metadata.get("class"), Some(&MetaValue::Str(want_class.into())), "{what}");
            if f.components() == 3 {
                assert_eq!(
                    g.metadata.get("vector_type"),
                    Some(&MetaValue::Str("invariant".into())),
                    "{what}"
                );
            }
        }
    }
}

/// A sparse field of scattered 16^3 blocks (not leaf-aligned: the data
/// window starts at a negative, odd corner) whose border is background:
/// sampling agrees everywhere, inside and outside the data window.
fn scattered(p: Precision, comps: usize, seed: u64) -> Field {
    let dw = Box3i::new([-37, -5, 11], [60, 70, 90]);
    let ext = Box3i::new([-40, -8, 0], [63, 71, 95]);
    let mut s = SparseField::new(ext, dw, comps, p, 4).unwrap();
    let mut rng = Rng(seed);
    let res = s.block_res();
    let bs = 16;
    for bk in 0..res[2] {
        for bj in 0..res[1] {
            for bi in 0..res[0] {
                if rng.f64() > 0.25 {
                    continue;
                }
                let o = [dw.min[0] + bi as i32 * bs, dw.min[1] + bj as i32 * bs, dw.min[2] + bk as i32 * bs];
                for z in 0..bs {
                    for y in 0..bs {
                        for x in 0..bs {
                            let ijk = [o[0] + x, o[1] + y, o[2] + z];
                            // Keep two voxels of background along the window's border.
                            let inside = (0..3).all(|a| ijk[a] >= dw.min[a] + 2 && ijk[a] <= dw.max[a] - 2);
                            // Some zeros inside blocks: inactive voxels in written leaves.
                            if !inside || rng.f64() < 0.2 {
                                continue;
                            }
                            for c in 0..comps {
                                s.set_voxel(ijk, c, value_for(&mut rng, p)).unwrap();
                            }
                        }
                    }
                }
            }
        }
    }
    Field::new("sim", "density", affine(), FieldData::Sparse(s))
}

#[test]
fn scattered_sparse_blocks_sample_equal_everywhere() {
    for (p, comps) in [(Precision::F32, 1), (Precision::F16, 1), (Precision::F64, 1), (Precision::F32, 3)] {
        let what = format!("{p:?} x{comps}");
        let f = scattered(p, comps, 11 + comps as u64);
        let file =
            round_trip(&format!("scattered_{}_{comps}.vdb", p.name()), &[&f], &WriteOptions::default());
        let g = file.load_index(0).unwrap();
        assert_eq!(g.precision(), p, "{what}");
        assert_voxels_equal(&f, &g, &what);
        // Far beyond the data window on every side.
        let dw = f.data_window();
        let lo = DVec3::from(dw.min.map(|v| f64::from(v) - 20.0));
        let hi = DVec3::from(dw.max.map(|v| f64::from(v) + 20.0));
        assert_samples_equal(&f, &g, lo, hi, 2000, &what);
        // The stored statistics match the tree.
        let vf = VdbFile::open(file.path()).unwrap();
        let grid = vf.load("density").unwrap();
        assert_eq!(vf.grids[0].stored_active_voxel_count(), Some(grid.tree.active_voxel_count()));
        assert_eq!(vf.grids[0].stored_index_bounds(), grid.tree.active_bounds());
        assert_eq!(vf.grids[0].saved_as_half, p == Precision::F16, "{what}");
        assert_eq!(vf.grids[0].instance_parent, "");
        // Exactly the non-background voxels are active.
        let mut want = 0u64;
        for k in dw.min[2]..=dw.max[2] {
            for j in dw.min[1]..=dw.max[1] {
                for i in dw.min[0]..=dw.max[0] {
                    if (0..comps).any(|c| f.voxel_f64([i, j, k], c).to_bits() != 0) {
                        want += 1;
                    }
                }
            }
        }
        assert_eq!(grid.tree.active_voxel_count(), want, "{what}");
    }
}

#[test]
fn grid_types_and_transform_names() {
    let cases = [
        (Precision::F16, 1, "Tree_float_5_4_3", true),
        (Precision::F32, 1, "Tree_float_5_4_3", false),
        (Precision::F64, 1, "Tree_double_5_4_3", false),
        (Precision::F16, 3, "Tree_vec3s_5_4_3", true),
        (Precision::F32, 3, "Tree_vec3s_5_4_3", false),
        (Precision::F64, 3, "Tree_vec3d_5_4_3", false),
    ];
    for (p, comps, ty, half) in cases {
        let f = scattered(p, comps, 3);
        let bytes = vdb::encode(&[&f]).unwrap();
        let vf = VdbFile::from_bytes("t.vdb", bytes).unwrap();
        assert_eq!((vf.header.file_version, vf.header.library_version), (224, (10, 0)));
        let g = &vf.grids[0];
        assert_eq!((g.grid_type.as_str(), g.saved_as_half), (ty, half), "{p:?} x{comps}");
        assert_eq!(g.transform.map_type, "AffineMap");
        assert_eq!(g.compression, 3, "zip + active mask");
        assert_eq!(
            g.metadata.get("file_compression"),
            Some(&vdb::MetaValue::String("zip + active values".into()))
        );
        assert_eq!(g.metadata.get("is_saved_as_half_float"), Some(&vdb::MetaValue::Bool(half)));
        assert_eq!(g.metadata.get("name"), Some(&vdb::MetaValue::String("density".into())));
    }
    // Scale (+ translate) matrices get OpenVDB's simplified map names.
    let dw = Box3i::new([0; 3], [7; 3]);
    let dense = |mapping: Mapping| {
        let mut d = DenseField::zeros(dw, dw, 1, Precision::F32).unwrap();
        d.set_voxel([1, 2, 3], 0, 1.0).unwrap();
        Field::new("a", "a", mapping, FieldData::Dense(d))
    };
    for (mapping, name) in [
        (Mapping::world_box(DVec3::splat(-0.5), DVec3::splat(0.5)).unwrap(), "UniformScaleTranslateMap"),
        (
            Mapping::world_box(DVec3::new(-0.5, 0.0, 1.0), DVec3::new(0.5, 3.0, 2.0)).unwrap(),
            "ScaleTranslateMap",
        ),
        // Index i at world (i + 0.5) * 0.25: a translation of 0.125.
        (Mapping::world_box(DVec3::ZERO, DVec3::splat(2.0)).unwrap(), "UniformScaleTranslateMap"),
        (Mapping::Null, "UniformScaleTranslateMap"),
        (affine(), "AffineMap"),
    ] {
        let f = dense(mapping);
        let vf = VdbFile::from_bytes("t.vdb", vdb::encode(&[&f]).unwrap()).unwrap();
        assert_eq!(vf.grids[0].transform.map_type, name);
        let file = round_trip(&format!("map_{name}.vdb"), &[&f], &WriteOptions::default());
        let g = file.load_index(0).unwrap();
        assert_voxels_equal(&f, &g, name);
        let (lo, hi) = (DVec3::splat(-3.0), DVec3::splat(11.0));
        assert_samples_equal(&f, &g, lo, hi, 500, name);
    }
    // Index i at world i * 2: a pure scale.
    let m = DMat4::from_scale(DVec3::splat(2.0)) * DMat4::from_translation(DVec3::splat(-0.5));
    let f = dense(Mapping::Matrix(MatrixMapping::from_voxel_to_world(m, dw).unwrap()));
    let vf = VdbFile::from_bytes("t.vdb", vdb::encode(&[&f]).unwrap()).unwrap();
    assert_eq!(vf.grids[0].transform.map_type, "UniformScaleMap");
}

/// Field3D-style fields `smoke:density` and `smoke:vel` in one file.
#[test]
fn two_grids_density_and_vel() {
    let mut density = scattered(Precision::F32, 1, 5);
    density.name = "smoke".into();
    let mut vel = scattered(Precision::F16, 3, 6);
    vel.name = "smoke".into();
    vel.attribute = "vel".into();
    let file = round_trip("density_vel.vdb", &[&density, &vel], &WriteOptions::default());
    let names: Vec<_> = file.fields().iter().map(|d| (d.name.clone(), d.attribute.clone())).collect();
    assert_eq!(
        names,
        [("density".to_string(), "density".to_string()), ("vel".to_string(), "vel".to_string())]
    );
    for (f, q) in [(&density, "density"), (&vel, "vel")] {
        let g = file.load(q).unwrap();
        assert_eq!((g.components(), g.precision()), (f.components(), f.precision()));
        assert_voxels_equal(f, &g, q);
        let (lo, hi) = interior(f);
        assert_samples_equal(f, &g, lo, hi, 300, q);
        assert_eq!(g.metadata.get("nimbus_field_name"), Some(&MetaValue::Str("smoke".into())));
    }
    // A repeated grid name gets OpenVDB's unique suffix.
    let vf = VdbFile::from_bytes("t.vdb", vdb::encode(&[&density, &density]).unwrap()).unwrap();
    let names: Vec<_> = vf.grids.iter().map(|g| (g.name.as_str(), g.unique_name.as_str())).collect();
    assert_eq!(names, [("density", "density"), ("density", "density\u{1e}1")]);
    // A field without an attribute is named after the field.
    let mut plain = density.clone();
    plain.attribute.clear();
    let vf = VdbFile::from_bytes("t.vdb", vdb::encode(&[&plain]).unwrap()).unwrap();
    assert_eq!(vf.grids[0].name, "smoke");
    assert!(vf.grids[0].metadata.get("nimbus_field_name").is_none());
}

#[test]
fn options_codecs_mask_and_half() {
    let f = scattered(Precision::F32, 1, 9);
    let v = scattered(Precision::F64, 3, 10);
    for codec in [WriteCodec::None, WriteCodec::Zip] {
        for active_mask in [false, true] {
            let o = WriteOptions { codec, active_mask, half: None };
            let what = format!("{o:?}");
            let file = round_trip(&format!("opt_{codec:?}_{active_mask}.vdb"), &[&f, &v], &o);
            for (i, src) in [&f, &v].into_iter().enumerate() {
                let g = file.load_index(i).unwrap();
                assert_voxels_equal(src, &g, &what);
            }
        }
    }
    // Zip makes the file smaller than raw values.
    let none =
        vdb::encode_with(&[&f], &WriteOptions { codec: WriteCodec::None, ..Default::default() }).unwrap();
    let zip = vdb::encode(&[&f]).unwrap();
    assert!(zip.len() < none.len(), "{} vs {}", zip.len(), none.len());

    // Half for every field: values rounded to f16, read back as f16.
    let o = WriteOptions { half: Some(true), ..Default::default() };
    let file = round_trip("opt_half.vdb", &[&f, &v], &o);
    for (i, src) in [&f, &v].into_iter().enumerate() {
        let g = file.load_index(i).unwrap();
        assert_eq!(g.precision(), Precision::F16);
        let dw = src.data_window();
        for k in dw.min[2]..=dw.max[2] {
            for j in dw.min[1]..=dw.max[1] {
                for x in dw.min[0]..=dw.max[0] {
                    for c in 0..src.components() {
                        let want = f16::from_f64(src.voxel_f64([x, j, k], c)).to_f64();
                        assert_eq!(g.voxel_f64([x, j, k], c).to_bits(), want.to_bits());
                    }
                }
            }
        }
    }
    // No half: an f16 field is written exactly as float.
    let h = scattered(Precision::F16, 1, 12);
    let file = round_trip("opt_nohalf.vdb", &[&h], &WriteOptions { half: Some(false), ..Default::default() });
    let g = file.load_index(0).unwrap();
    assert_eq!(g.precision(), Precision::F32);
    assert_voxels_equal(&h, &g, "f16 as float");
}

/// A sparse field whose blocks all share a non-zero empty value writes it as
/// the background.
#[test]
fn shared_empty_value_is_the_background() {
    let dw = Box3i::new([-20, 0, 0], [40, 30, 30]);
    let mut s = SparseField::new(dw, dw, 1, Precision::F32, 3).unwrap();
    for idx in 0..s.block_count() {
        s.set_empty_index(idx, &[0.25f32]).unwrap();
    }
    s.set_voxel([3, 4, 5], 0, 2.0).unwrap();
    let f = Field::new("fog", "density", affine(), FieldData::Sparse(s));
    let vf = VdbFile::from_bytes("t.vdb", vdb::encode(&[&f]).unwrap()).unwrap();
    assert_eq!(vf.grids[0].background, Some(vdb::Background::Float(0.25)));
    let grid = vf.load("density").unwrap();
    assert_eq!((grid.tree.leaf_count(), grid.tree.active_voxel_count()), (1, 1));
    let file = round_trip("shared_empty.vdb", &[&f], &WriteOptions::default());
    let g = file.load_index(0).unwrap();
    assert_voxels_equal(&f, &g, "shared empty");
    let lo = DVec3::from(dw.min.map(|v| f64::from(v) - 10.0));
    let hi = DVec3::from(dw.max.map(|v| f64::from(v) + 10.0));
    assert_samples_equal(&f, &g, lo, hi, 1000, "shared empty");
}

#[test]
fn empty_field() {
    let dw = Box3i::new([-5, -5, -5], [20, 20, 20]);
    let s = SparseField::new(dw, dw, 1, Precision::F32, 4).unwrap();
    let f = Field::new("empty", "density", affine(), FieldData::Sparse(s));
    let bytes = vdb::encode(&[&f]).unwrap();
    let vf = VdbFile::from_bytes("t.vdb", bytes).unwrap();
    let grid = vf.load("density").unwrap();
    assert_eq!((grid.tree.leaf_count(), grid.tree.active_voxel_count()), (0, 0));
    assert_eq!(vf.grids[0].stored_active_voxel_count(), Some(0));
    // OpenVDB's empty bounding box.
    assert_eq!(vf.grids[0].stored_index_bounds(), Some(([i32::MAX; 3], [i32::MIN; 3])));
    let file = round_trip("empty.vdb", &[&f], &WriteOptions::default());
    let g = file.load_index(0).unwrap();
    assert_voxels_equal(&f, &g, "empty");
    assert_samples_equal(&f, &g, DVec3::splat(-10.0), DVec3::splat(30.0), 200, "empty");
    // Also a dense field of zeros, as half.
    let d = DenseField::zeros(dw, dw, 3, Precision::F16).unwrap();
    let f = Field::new("z", "vel", affine(), FieldData::Dense(d));
    let file = round_trip("empty_half_vec.vdb", &[&f], &WriteOptions::default());
    assert_voxels_equal(&f, &file.load_index(0).unwrap(), "empty half vec");
}

#[test]
fn encoding_is_deterministic() {
    let a = scattered(Precision::F32, 1, 21);
    let b = scattered(Precision::F16, 3, 22);
    let one = vdb::encode(&[&a, &b]).unwrap();
    let two = vdb::encode(&[&a.clone(), &b.clone()]).unwrap();
    assert!(one == two, "two encodings differ");
    let path = tmp("deterministic.vdb");
    vdb::write(&path, &[&a, &b]).unwrap();
    assert!(std::fs::read(&path).unwrap() == one, "write() differs from encode()");
    // The UUID is a well-formed version-8 UUID that depends on the content.
    let vf = VdbFile::from_bytes("t.vdb", one).unwrap();
    let uuid = &vf.header.uuid;
    assert_eq!(uuid.len(), 36);
    assert_eq!(uuid.split('-').map(str::len).collect::<Vec<_>>(), [8, 4, 4, 4, 12]);
    assert_eq!(&uuid[14..15], "8");
    let other = VdbFile::from_bytes("t.vdb", vdb::encode(&[&a]).unwrap()).unwrap();
    assert_ne!(&other.header.uuid, uuid);
}

#[test]
fn errors_name_the_file_and_field() {
    let mac = Field::new("smoke", "vel", affine(), field_common::mac(Precision::F32, 1));
    let e = vdb::encode(&[&mac]).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("smoke:vel"), "{e}");
    assert!(e.message.contains("MAC"), "{e}");

    let frustum = mappings().into_iter().find(|(n, _)| *n == "frustum_uniform").unwrap().1;
    let f = Field::new("cam", "density", frustum, field_common::dense(Precision::F32, 1, 2));
    let path = tmp("frustum.vdb");
    let _ = std::fs::remove_file(&path);
    let e = vdb::write(&path, &[&f]).unwrap_err();
    assert_eq!((e.path.as_path(), e.field.as_deref()), (path.as_path(), Some("cam:density")), "{e}");
    assert!(e.to_string().contains("frustum mappings are not written"), "{e}");
    // Nothing is left behind, under the final name or a temporary one.
    assert!(!path.exists());
    let leftovers: Vec<_> = std::fs::read_dir(path.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("frustum.vdb"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");

    let moving = mappings().into_iter().find(|(n, _)| *n == "matrix_motion").unwrap().1;
    let f = Field::new("blur", "density", moving, field_common::dense(Precision::F32, 1, 3));
    let e = vdb::encode(&[&f]).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("blur:density"));
    assert!(e.message.contains("time-sampled"), "{e}");

    // The bad field is named even after good ones.
    let good = scattered(Precision::F32, 1, 4);
    let e = vdb::encode(&[&good, &mac]).unwrap_err();
    assert_eq!(e.field.as_deref(), Some("smoke:vel"));

    let mut nameless = good.clone();
    nameless.name.clear();
    nameless.attribute.clear();
    assert!(vdb::encode(&[&nameless]).unwrap_err().message.contains("name"));
}

/// A dense field filling whole leaves and Node4/Node5 boundaries (negative
/// coordinates across a 4096 root boundary), every voxel non-zero.
#[test]
fn dense_field_across_node_boundaries() {
    let dw = Box3i::new([-4100, 120, -9], [-4070, 140, 9]);
    let n = dw.voxel_count().unwrap() as usize;
    let mut rng = Rng(99);
    let vals: Vec<f32> = (0..n).map(|_| rng.range(0.5, 2.0) as f32).collect();
    let d = DenseField::from_voxels(EXTENTS, dw, 1, Voxels::F32(vals)).unwrap();
    let f = Field::new("big", "density", affine(), FieldData::Dense(d));
    let file = round_trip("dense_boundaries.vdb", &[&f], &WriteOptions::default());
    let g = file.load_index(0).unwrap();
    assert_voxels_equal(&f, &g, "dense");
    let (lo, hi) = interior(&f);
    assert_samples_equal(&f, &g, lo, hi, 500, "dense");
    let vf = VdbFile::open(file.path()).unwrap();
    let grid = vf.load("density").unwrap();
    assert_eq!(grid.tree.active_voxel_count(), n as u64);
    assert_eq!(grid.tree.active_bounds(), Some((dw.min, dw.max)));
    let _ = DATA_WINDOW;
}

/// `pyopenvdb` (Debian's python3-openvdb, OpenVDB 10) reads the files:
/// `scripts/check_vdb_write.py` checks names, types, values, active counts
/// and transforms. Run with `cargo test -p nimbus-runtime --test vdb_write
/// -- --ignored` on a machine with `/usr/bin/python3 -c "import pyopenvdb"`.
/// With `NIMBUS_VDB_REWRITE` naming a build of `scripts/vdb_rewrite.cpp`,
/// OpenVDB's C++ library also reads every file (double grids too, which
/// pyopenvdb lacks) and writes it again with OpenVDB's own writer, and that
/// file must read back here voxel for voxel.
#[test]
#[ignore]
fn real_openvdb_reads_the_files() {
    let dir = tmp("openvdb");
    std::fs::create_dir_all(&dir).unwrap();
    let density = scattered(Precision::F32, 1, 31);
    let mut vel = scattered(Precision::F16, 3, 32);
    vel.attribute = "vel".into();
    let dbl = scattered(Precision::F64, 1, 33);
    let mut vel64 = scattered(Precision::F64, 3, 34);
    vel64.attribute = "vel".into();
    let mut dense_data = DenseField::zeros(EXTENTS, EXTENTS, 1, Precision::F32).unwrap();
    dense_data.set_voxel([3, 4, 5], 0, 1.5).unwrap();
    dense_data.set_voxel([-2, 0, 1], 0, -0.75).unwrap();
    let scaled = Field::new(
        "box",
        "density",
        Mapping::world_box(DVec3::new(-1.0, 0.0, 2.0), DVec3::new(1.0, 3.0, 2.5)).unwrap(),
        FieldData::Dense(dense_data),
    );
    let cases: Vec<(&str, Vec<&Field>, WriteOptions)> = vec![
        ("zip.vdb", vec![&density, &vel], WriteOptions::default()),
        ("none.vdb", vec![&density, &vel], WriteOptions { codec: WriteCodec::None, ..Default::default() }),
        ("nomask.vdb", vec![&density, &vel], WriteOptions { active_mask: false, ..Default::default() }),
        // pyopenvdb registers only bool, float and vec3s grids: double
        // grids go through vdb_rewrite alone.
        ("scaled.vdb", vec![&scaled], WriteOptions::default()),
        ("double.vdb", vec![&dbl, &vel64], WriteOptions::default()),
    ];
    let rewrite = std::env::var_os("NIMBUS_VDB_REWRITE");
    let script = nimbus_tests::repo().join("scripts/check_vdb_write.py");
    for (name, fields, o) in cases {
        let path = dir.join(name);
        vdb::write_with(&path, &fields, &o).unwrap();
        // What pyopenvdb must find: per grid, name, active count, a few values
        // and the world position of index (1, 2, 3).
        let mut expect = Vec::new();
        for f in &fields {
            let file = io::open(&path).unwrap();
            let vf = VdbFile::open(&path).unwrap();
            let gi = vf.grids.iter().position(|g| g.name == f.attribute).unwrap();
            let grid = vf.load(&vf.grids[gi].unique_name).unwrap();
            let dw = f.data_window();
            let mut probes = Vec::new();
            let mut rng = Rng(5);
            for _ in 0..64 {
                let ijk =
                    [0, 1, 2].map(|a| dw.min[a] + (rng.f64() * f64::from(dw.max[a] - dw.min[a] + 1)) as i32);
                let v: Vec<f64> = (0..f.components()).map(|c| f.voxel_f64(ijk, c)).collect();
                probes.push(serde_json::json!({ "ijk": ijk, "value": v }));
            }
            let w = f.mapping_at(0.0).voxel_to_world(DVec3::new(1.5, 2.5, 3.5));
            expect.push(serde_json::json!({
                "name": f.attribute,
                "active": grid.tree.active_voxel_count(),
                "probes": probes,
                "index_123_world": [w.x, w.y, w.z],
            }));
            drop(file);
        }
        if let Some(tool) = &rewrite {
            let again = dir.join(format!("rewritten_{name}"));
            let out = std::process::Command::new(tool).arg(&path).arg(&again).output().unwrap();
            assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
            print!("{}", String::from_utf8_lossy(&out.stdout));
            let file = io::open(&again).unwrap();
            for f in &fields {
                let g = file.load(&f.attribute).unwrap();
                assert_eq!(g.precision(), f.precision(), "{name}");
                assert_voxels_equal(f, &g, &format!("{name} rewritten by OpenVDB"));
                let (lo, hi) = interior(f);
                assert_samples_equal(f, &g, lo, hi, 200, name);
            }
        }
        if name == "double.vdb" {
            continue;
        }
        let json = dir.join(format!("{name}.json"));
        std::fs::write(&json, serde_json::to_string(&expect).unwrap()).unwrap();
        let out = std::process::Command::new("/usr/bin/python3")
            .arg(&script)
            .arg(&path)
            .arg(&json)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{name}: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
}
