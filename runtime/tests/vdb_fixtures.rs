//! Every fixture written by OpenVDB 10.0.1 (`scripts/make_vdb_fixtures.py`)
//! must decode to exactly what OpenVDB itself reads back from it, as recorded
//! in the fixture's JSON: header facts, background, active voxel count and
//! bounds, leaf count, map type, index-to-world samples, every active voxel,
//! every active tile and (value, active) probes at random and tile coordinates.

use nimbus_runtime::io::vdb::{CodecKind, GridTree, Tree, ValueType, VdbFile, VdbValue};
use serde_json::Value;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/vdb")
}

fn fixtures() -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(data_dir())
        .expect("fixture dir")
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".vdb"))
        .map(|n| n.trim_end_matches(".vdb").to_owned())
        // double_zip has no JSON of its own (see double_grid_matches_its_float_source).
        .filter(|n| data_dir().join(format!("{n}.json")).exists())
        .collect();
    v.sort();
    v
}

fn coord(v: &Value) -> [i32; 3] {
    let a = v.as_array().expect("coord");
    [0, 1, 2].map(|i| a[i].as_i64().expect("int") as i32)
}

fn f64s(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().map(|x| x.as_f64().expect("number")).collect(),
        x => vec![x.as_f64().expect("number")],
    }
}

/// JSON holds f32 values widened to f64; serde_json's parse may be off by an
/// f64 ulp, which rounding back to f32 removes, so f32 equality stays exact.
fn f32s(v: &Value) -> Vec<f32> {
    f64s(v).into_iter().map(|x| x as f32).collect()
}

trait Comps: VdbValue {
    fn comps(self) -> Vec<f32>;
}
impl Comps for f32 {
    fn comps(self) -> Vec<f32> {
        vec![self]
    }
}
impl Comps for [f32; 3] {
    fn comps(self) -> Vec<f32> {
        self.to_vec()
    }
}

fn check_tree<T: Comps>(ctx: &str, tree: &Tree<T>, g: &Value) {
    assert_eq!(tree.background.comps(), f32s(&g["background"]), "{ctx}: background");
    for vox in g["voxels"].as_array().expect("voxels") {
        let p = coord(&vox[0]);
        let (v, active) = tree.get(p);
        assert!(active, "{ctx}: voxel {p:?} should be active");
        assert_eq!(v.comps(), f32s(&vox[1]), "{ctx}: voxel {p:?}");
    }
    for pr in g["probes"].as_array().expect("probes") {
        let p = coord(&pr[0]);
        let (v, active) = tree.get(p);
        assert_eq!(v.comps(), f32s(&pr[1]), "{ctx}: probe {p:?} value");
        assert_eq!(active, pr[2].as_bool().expect("bool"), "{ctx}: probe {p:?} active");
    }
    // Active tiles: OpenVDB depth 0 = root tile (4096^3), 1 = Node5 tile
    // (128^3), 2 = Node4 tile (8^3).
    let mut ours = Vec::new();
    tree.for_each_tile(&mut |o, log2, v, active| {
        if active {
            ours.push((o, log2, v.comps()));
        }
    });
    let want = g["tiles"].as_array().expect("tiles");
    assert_eq!(ours.len(), want.len(), "{ctx}: active tile count");
    for t in want {
        let (lo, hi) = (coord(&t[0]), coord(&t[1]));
        let log2 = [12, 7, 3][t[3].as_u64().expect("depth") as usize];
        assert_eq!(hi[0] - lo[0] + 1, 1 << log2, "{ctx}: tile size");
        assert!(ours.contains(&(lo, log2, f32s(&t[2]))), "{ctx}: tile at {lo:?} missing");
    }
}

#[test]
fn fixtures_match_openvdb() {
    let names = fixtures();
    assert!(names.len() >= 14, "fixtures missing: {names:?}");
    for name in names {
        let path = data_dir().join(format!("{name}.vdb"));
        let json: Value = serde_json::from_str(
            &std::fs::read_to_string(data_dir().join(format!("{name}.json"))).expect("json"),
        )
        .expect("valid json");
        let file = VdbFile::open(&path).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(file.header.file_version, 224, "{name}");
        assert_eq!(file.header.library_version, (10, 0), "{name}");
        let want_grids = json["grids"].as_array().expect("grids");
        let supported = file.grids.iter().filter(|g| g.value_type.is_some()).count();
        assert_eq!(supported, want_grids.len(), "{name}: grid count");
        for u in json["unsupported"].as_array().expect("unsupported") {
            let u = u.as_str().expect("name");
            let info = file.grid(u).expect("unsupported grids are listed");
            assert_eq!(info.value_type, None);
            let e = file.load(u).unwrap_err().to_string();
            assert!(e.contains(&format!("grid '{u}'")) && e.contains("is not supported"), "{e}");
        }
        for g in want_grids {
            let gname = g["name"].as_str().expect("name");
            let ctx = format!("{name}/{gname}");
            let info = file.grid(gname).unwrap_or_else(|| panic!("{ctx}: not listed"));
            assert_eq!(u64::from(info.compression), json["compression"].as_u64().expect("flags"), "{ctx}");
            let codec = match info.compression & 5 {
                4 => CodecKind::Blosc,
                1 => CodecKind::Zip,
                _ => CodecKind::None,
            };
            assert_eq!(info.codec(), codec);
            assert_eq!(info.saved_as_half, g["saved_as_half"].as_bool().expect("half"), "{ctx}");
            assert_eq!(info.transform.map_type, g["map_type"].as_str().expect("map"), "{ctx}");
            for s in g["index_to_world"].as_array().expect("samples") {
                let p = f64s(&s[0]);
                let want = f64s(&s[1]);
                let got = info.transform.index_to_world([p[0], p[1], p[2]]);
                for i in 0..3 {
                    assert!(
                        (got[i] - want[i]).abs() <= 1e-12 * (1.0 + want[i].abs()),
                        "{ctx}: {p:?} -> {got:?}"
                    );
                }
                // And back.
                let back = info.transform.world_to_index(got);
                for i in 0..3 {
                    assert!((back[i] - p[i]).abs() <= 1e-9 * (1.0 + p[i].abs()), "{ctx}: inverse {back:?}");
                }
            }
            let grid = file.load(gname).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                grid.tree.active_voxel_count(),
                g["active_voxel_count"].as_u64().expect("count"),
                "{ctx}"
            );
            assert_eq!(grid.tree.leaf_count() as u64, g["leaf_count"].as_u64().expect("leaves"), "{ctx}");
            let bounds = grid.tree.active_bounds();
            match &g["active_bounds"] {
                Value::Null => assert_eq!(bounds, None),
                b => assert_eq!(bounds, Some((coord(&b[0]), coord(&b[1]))), "{ctx}: bounds"),
            }
            match (&grid.tree, g["value_type"].as_str().expect("type")) {
                (GridTree::Float(t), "float") => {
                    assert_eq!(info.value_type, Some(ValueType::Float));
                    check_tree(&ctx, t, g)
                }
                (GridTree::Vec3s(t), "vec3s") => {
                    assert_eq!(info.value_type, Some(ValueType::Vec3s));
                    check_tree(&ctx, t, g)
                }
                (_, t) => panic!("{ctx}: decoded the wrong value type for {t}"),
            }
        }
    }
}

#[test]
fn double_grid_matches_its_float_source() {
    // double_zip.vdb is OpenVDB's value-converting copy of float_zip.vdb as a
    // DoubleGrid: every value is the float value widened exactly.
    let file = VdbFile::open(data_dir().join("double_zip.vdb")).expect("open");
    let info = file.grid("density").expect("density");
    assert_eq!((info.grid_type.as_str(), info.value_type), ("Tree_double_5_4_3", Some(ValueType::Double)));
    let json: Value =
        serde_json::from_str(&std::fs::read_to_string(data_dir().join("float_zip.json")).unwrap()).unwrap();
    let g = &json["grids"][0];
    let grid = file.load("density").expect("load");
    let GridTree::Double(t) = &grid.tree else { panic!("not a double tree") };
    assert_eq!(grid.tree.active_voxel_count(), g["active_voxel_count"].as_u64().unwrap());
    assert_eq!(t.background, g["background"].as_f64().unwrap());
    for (p, v) in
        g["voxels"].as_array().unwrap().iter().chain(g["probes"].as_array().unwrap()).map(|x| (&x[0], &x[1]))
    {
        let p = coord(p);
        assert_eq!(t.get(p).0 as f32, v.as_f64().unwrap() as f32, "{p:?}");
        // Widened from f32: the double must be exactly an f32 value.
        assert_eq!(f64::from(t.get(p).0 as f32), t.get(p).0);
    }
}

#[test]
fn instances_share_the_parent_tree() {
    let file = VdbFile::open(data_dir().join("instance_bool_blosc.vdb")).expect("open");
    let inst = file.grid("instance").expect("instance");
    assert_eq!(inst.instance_parent, "parent");
    assert_eq!(inst.transform.map_type, "ScaleTranslateMap");
    let (a, b) = (file.load("parent").unwrap(), file.load("instance").unwrap());
    assert_eq!(a.tree, b.tree);
    assert_ne!(a.info.transform, b.info.transform);
    assert_eq!(file.grid("mask").unwrap().grid_type, "Tree_bool_5_4_3");
}

#[test]
fn grid_metadata_is_read() {
    let file = VdbFile::open(data_dir().join("multi_blosc.vdb")).expect("open");
    let t = file.grid("temperature").expect("temperature");
    use nimbus_runtime::io::vdb::MetaValue;
    assert_eq!(t.metadata.get("units"), Some(&MetaValue::String("kelvin".into())));
    assert_eq!(t.metadata.get("scale"), Some(&MetaValue::Double(2.5)));
    assert!(file.grid("density").expect("density").metadata.get("units").is_none());
}
