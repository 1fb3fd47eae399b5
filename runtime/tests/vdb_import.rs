//! VDB grids through the volume-file interface (`io::open`): imported into
//! sparse fields with bit-exact voxels, background outside, and the
//! index-to-world transform as the mapping (linear and frustum).

use glam::DVec3;
use nimbus_runtime::field::{FieldKind, Interp, Precision};
use nimbus_runtime::io;
use serde_json::Value;
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/vdb").join(name)
}

#[test]
fn cloud64_through_io_open() {
    let f = io::open("/work/shared/reference/cloud64/density_64.vdb").expect("open");
    assert_eq!(f.format(), io::Format::Vdb);
    assert_eq!(f.fields().len(), 1);
    let d = &f.fields()[0];
    assert_eq!(
        (d.name.as_str(), d.kind, d.components, d.precision),
        ("density", FieldKind::Sparse, 1, Precision::F32)
    );
    assert!(f.loaded(0).is_none(), "open must not read voxels");
    // The directory read touches a few KB of the 178 KB file (its 4 KB read
    // blocks), not the 172 KB of grid data.
    let opened = f.bytes_read().expect("counted");
    assert!(opened <= 16 * 1024, "{opened}");
    let field = f.load("density").expect("load");
    assert!(f.bytes_read().unwrap() >= opened + 170_000);
    let raw = std::fs::read("/work/shared/reference/cloud64/density_64.raw").expect("raw");
    let m = field.mapping_at(0.0);
    for z in 0..64i32 {
        for y in 0..64i32 {
            for x in 0..64i32 {
                let i = ((z * 64 + y) * 64 + x) as usize * 4;
                let want = f32::from_le_bytes([raw[i], raw[i + 1], raw[i + 2], raw[i + 3]]);
                assert_eq!(field.voxel_f64([x, y, z], 0), f64::from(want), "({x},{y},{z})");
            }
        }
    }
    // Placement: voxel i's centre (voxel space i + 0.5) at world -0.5 + (i + 0.5) / 64.
    for (i, j, k) in [(0, 0, 0), (63, 0, 31), (10, 20, 30)] {
        let w = m.voxel_to_world(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5));
        let want = DVec3::new(i as f64, j as f64, k as f64).map(|v| -0.5 + (v + 0.5) / 64.0);
        assert!((w - want).abs().max_element() < 1e-12, "{w} vs {want}");
        let back = m.world_to_voxel(want);
        assert!(
            (back - DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5)).abs().max_element() < 1e-9
        );
        let idx = ((k * 64 + j) * 64 + i) as usize * 4;
        let want_v = f32::from_le_bytes([raw[idx], raw[idx + 1], raw[idx + 2], raw[idx + 3]]);
        assert_eq!(field.sample_world(want, 0.0, Interp::Nearest)[0], want_v);
    }
    // Outside the grid the field holds the background (0).
    for p in [DVec3::new(0.9, 0.0, 0.0), DVec3::new(0.0, -3.0, 0.2), DVec3::splat(0.51)] {
        assert_eq!(field.sample_world(p, 0.0, Interp::Linear)[0], 0.0, "{p}");
    }
}

#[test]
fn fixtures_through_io_open() {
    for name in ["float_blosc", "float_none", "half_zip", "vec3_affine_blosc", "frustum_blosc", "multi_blosc"]
    {
        let json: Value =
            serde_json::from_str(&std::fs::read_to_string(data(&format!("{name}.json"))).unwrap()).unwrap();
        let f = io::open(data(&format!("{name}.vdb"))).unwrap_or_else(|e| panic!("{e}"));
        for g in json["grids"].as_array().unwrap() {
            let gname = g["name"].as_str().unwrap();
            let ctx = format!("{name}/{gname}");
            let field = f.load(gname).unwrap_or_else(|e| panic!("{e}"));
            let half = g["saved_as_half"].as_bool().unwrap();
            assert_eq!(field.precision(), if half { Precision::F16 } else { Precision::F32 }, "{ctx}");
            let bg: Vec<f64> = match &g["background"] {
                Value::Array(a) => a.iter().map(|v| v.as_f64().unwrap()).collect(),
                v => vec![v.as_f64().unwrap()],
            };
            let nc = bg.len();
            assert_eq!(field.components(), nc);
            let comps = |v: &Value| -> Vec<f32> {
                match v {
                    Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap() as f32).collect(),
                    x => vec![x.as_f64().unwrap() as f32],
                }
            };
            // Every active voxel and every probe inside the data window is exact;
            // outside it the field reads the background.
            let mut checked = 0;
            let dw = field.data_window();
            let voxels = g["voxels"].as_array().unwrap().iter().map(|v| (&v[0], &v[1]));
            let probes = g["probes"].as_array().unwrap().iter().map(|v| (&v[0], &v[1]));
            for (p, v) in voxels.chain(probes) {
                let p: Vec<i32> = p.as_array().unwrap().iter().map(|x| x.as_i64().unwrap() as i32).collect();
                let p = [p[0], p[1], p[2]];
                let want = comps(v);
                let got: Vec<f32> = (0..nc).map(|c| field.voxel_f64(p, c) as f32).collect();
                if dw.contains(p) {
                    assert_eq!(got, want, "{ctx}: voxel {p:?}");
                    checked += 1;
                }
            }
            assert!(checked > 50, "{ctx}: {checked}");
            let outside = [dw.max[0] + 100, dw.max[1], dw.max[2]];
            let got: Vec<f32> = (0..nc).map(|c| field.voxel_f64(outside, c) as f32).collect();
            assert_eq!(got, bg.iter().map(|&v| v as f32).collect::<Vec<_>>(), "{ctx}: outside");
            // The mapping is the VDB transform, with VDB index i at voxel-space i + 0.5.
            let m = field.mapping_at(0.0);
            for s in g["index_to_world"].as_array().unwrap() {
                let p: Vec<f64> = s[0].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                let w: Vec<f64> = s[1].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
                let got = m.voxel_to_world(DVec3::new(p[0] + 0.5, p[1] + 0.5, p[2] + 0.5));
                let want = DVec3::new(w[0], w[1], w[2]);
                assert!(
                    (got - want).abs().max_element() < 1e-9 * (1.0 + want.abs().max_element()),
                    "{ctx}: {p:?} -> {got} vs {want}"
                );
                let back = m.world_to_voxel(want);
                assert!(
                    (back - DVec3::new(p[0] + 0.5, p[1] + 0.5, p[2] + 0.5)).abs().max_element() < 1e-7,
                    "{ctx}: {back}"
                );
            }
        }
    }
}

#[test]
fn grid_too_large_for_the_field_model_is_an_error() {
    // The tiles fixture has an active 4096^3 root tile.
    let f = io::open(data("tiles_blosc.vdb")).expect("directory reads");
    let e = f.load("tiles").unwrap_err().to_string();
    assert!(e.contains("tiles_blosc.vdb") && e.contains("field 'tiles'") && e.contains("voxels"), "{e}");
}

/// The field mapping built from a VDB frustum reproduces the VDB map at
/// points all over (and beyond) the extents, for tapers below 1 and the
/// untapered (affine) case, whatever the extents, with a general second map.
#[test]
fn frustum_mapping_matches_the_vdb_map() {
    use nimbus_runtime::field::Box3i;
    use nimbus_runtime::io::vdb::import::mapping;
    use nimbus_runtime::io::vdb::{Map, Transform};
    let second = [[0.0, 0.6, 0.1, 0.0], [-0.5, 0.0, 0.2, 0.0], [0.1, 0.0, 0.3, 0.0], [1.0, -2.0, 3.0, 1.0]];
    for taper in [1.0, 0.8, 0.3] {
        for extents in [Box3i::new([-10, -5, 0], [29, 24, 49]), Box3i::new([-16, -8, -8], [39, 31, 63])] {
            let t = Transform {
                map_type: "NonlinearFrustumMap".into(),
                map: Map::Frustum {
                    bbox_min: [-10.0, -5.0, 0.0],
                    bbox_max: [30.0, 25.0, 50.0],
                    taper,
                    depth: 7.0,
                    second,
                },
            };
            let m = mapping(&t, extents).unwrap().at(0.0, extents);
            for p in [
                [0.0, 0.0, 0.0],
                [-10.0, -5.0, 0.0],
                [29.0, 24.0, 49.0],
                [3.5, -2.25, 17.0],
                [12.0, 30.0, 45.0],
            ] {
                let want = DVec3::from(t.index_to_world(p));
                let v = DVec3::new(p[0] + 0.5, p[1] + 0.5, p[2] + 0.5);
                let got = m.voxel_to_world(v);
                assert!((got - want).abs().max_element() < 1e-9, "taper {taper} {p:?}: {got} vs {want}");
                let back = m.world_to_voxel(want);
                assert!((back - v).abs().max_element() < 1e-8, "taper {taper} {p:?}: {back} vs {v}");
            }
        }
    }
    let t = Transform {
        map_type: "NonlinearFrustumMap".into(),
        map: Map::Frustum { bbox_min: [0.0; 3], bbox_max: [10.0; 3], taper: 2.0, depth: 1.0, second },
    };
    let e = mapping(&t, Box3i::new([0; 3], [9; 3])).unwrap_err();
    assert!(e.contains("taper 2"), "{e}");
}
