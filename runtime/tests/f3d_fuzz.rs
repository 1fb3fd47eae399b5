//! Fuzz-style robustness: truncating and bit-flipping the Field3D fixtures
//! (the four reference files and written files with sparse vector, MAC and
//! frustum layers) at a few hundred offsets never panics; truncations are
//! always refused with an error naming the file.

use crate::field_common;

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use field_common::*;
use nimbus_runtime::field::{Field, Precision};
use nimbus_runtime::io::{self, f3d};

/// Opens and loads every field; Ok(()) only if all of it worked.
fn try_everything(path: &Path) -> Result<(), String> {
    let file = io::open(path).map_err(|e| e.to_string())?;
    for i in 0..file.fields().len() {
        let f = file.load_index(i).map_err(|e| e.to_string())?;
        // Touch the data so corrupt-but-accepted fields are exercised.
        let _ = f.sample(glam::Vec3::splat(3.3), Default::default());
        let _ = f.world_bounds(0.5);
    }
    Ok(())
}

fn fixtures() -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    for name in ["dense_float.f3d", "sparse_half.f3d"] {
        out.push((name.to_string(), std::fs::read(reference(&format!("field3d/{name}"))).unwrap()));
    }
    let maps = mappings();
    let a =
        Field::new("smoke", "vel", maps[4].1.clone(), sparse(Precision::F32, 3, 1)).with_metadata(metadata());
    let b = Field::new("smoke", "mac", maps[4].1.clone(), mac(Precision::F16, 2));
    let c = Field::new("fire", "temp", maps[2].1.clone(), dense(Precision::F64, 1, 3));
    out.push(("written.f3d".to_string(), f3d::encode(&[&a, &b, &c]).unwrap()));
    out
}

#[test]
fn truncated_and_bit_flipped_files_never_panic() {
    let dir = std::env::temp_dir().join(format!("nimbus_f3d_fuzz_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("case.f3d");
    let mut cases = 0;
    let mut flip_errors = 0;
    let mut rng = Rng(2024);
    for (name, bytes) in fixtures() {
        try_everything(&{
            std::fs::write(&path, &bytes).unwrap();
            path.clone()
        })
        .unwrap_or_else(|e| panic!("{name} must load intact: {e}"));
        let len = bytes.len();
        // Truncations: every prefix length class, denser near the start
        // where the superblock and object headers live.
        let mut cuts: Vec<usize> = (0..40).map(|i| i * 13).collect();
        cuts.extend((0..50).map(|_| (rng.next_u64() as usize) % len));
        for cut in cuts {
            std::fs::write(&path, &bytes[..cut.min(len - 1)]).unwrap();
            let r = catch_unwind(AssertUnwindSafe(|| try_everything(&path)));
            let r = r.unwrap_or_else(|_| panic!("{name} truncated at {cut}: panic"));
            // A truncated HDF5 file loses its end-of-file data; every read
            // past the cut must fail, so the whole file cannot load.
            let e = r.expect_err(&format!("{name} truncated at {cut} loaded"));
            assert!(e.contains("case.f3d"), "{e}");
            cases += 1;
        }
        // Bit flips: the first 4 KiB (headers) densely, the rest sparsely.
        for n in 0..60 {
            let off = if n < 40 {
                (rng.next_u64() as usize) % len.min(4096)
            } else {
                (rng.next_u64() as usize) % len
            };
            let mut b = bytes.clone();
            b[off] ^= 1 << (rng.next_u64() % 8);
            std::fs::write(&path, &b).unwrap();
            let r = catch_unwind(AssertUnwindSafe(|| try_everything(&path)));
            let r = r.unwrap_or_else(|_| panic!("{name} bit flip at {off}: panic"));
            flip_errors += usize::from(r.is_err());
            cases += 1;
        }
    }
    println!("{cases} corrupt cases, {flip_errors} bit flips refused (others hit voxel data)");
    assert!(cases >= 300, "{cases}");
    assert!(flip_errors > 0, "header bit flips must be detected");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn non_field3d_inputs_are_refused_with_the_reason() {
    let dir = std::env::temp_dir().join(format!("nimbus_f3d_bad_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // Wrong magic.
    let p = dir.join("text.f3d");
    std::fs::write(&p, b"this is not an HDF5 file at all, just text").unwrap();
    let e = io::open(&p).unwrap_err().to_string();
    assert!(e.contains("text.f3d") && e.contains("not a Field3D"), "{e}");
    // Empty file.
    let p = dir.join("empty.f3d");
    std::fs::write(&p, b"").unwrap();
    assert!(io::open(&p).unwrap_err().to_string().contains("empty.f3d"));
    // Missing file.
    let e = io::open(dir.join("missing.f3d")).unwrap_err().to_string();
    assert!(e.contains("missing.f3d") && e.contains("cannot open"), "{e}");
    // Unknown extension.
    let e = io::open(dir.join("x.exr")).unwrap_err().to_string();
    assert!(e.contains("unknown volume file extension"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

/// Builds a one-layer file by hand with the given layer attributes, so
/// that the reader's own validation (not HDF5's) is what refuses it.
fn hand_made(
    layer_attrs: Vec<hdf5_writer::AttributeBuilder>,
    mapping: Vec<hdf5_writer::AttributeBuilder>,
) -> Vec<u8> {
    use hdf5_writer::{AttributeBuilder, DatasetBuilder, Hdf5Builder, WriteOptions};
    let mut b = Hdf5Builder::new()
        .group_attribute("p.0", AttributeBuilder::fixed_string("is_field3d_partition", "1"));
    for a in mapping {
        b = b.group_attribute("p.0/mapping", a);
    }
    for a in layer_attrs {
        b = b.group_attribute("p.0/density", a);
    }
    b = b.dataset(DatasetBuilder::typed_data("p.0/density/data", vec![8u64], &[0.5f32; 8]).unwrap());
    b.into_plan().unwrap().encode(WriteOptions::default()).unwrap()
}

#[test]
fn impossible_headers_are_refused_before_allocating() {
    use hdf5_writer::AttributeBuilder as A;
    let ident = [1.0f64, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., 0., 0., 1.];
    let mapping = |m: &[f64]| {
        vec![
            A::fixed_string("mapping_type", "MatrixFieldMapping"),
            A::vector("MatrixFieldMapping data", m).unwrap(),
        ]
    };
    let layer = |class: &str, dw: [i32; 6], comps: i32| {
        vec![
            A::fixed_string("class_type", "field3d_layer"),
            A::fixed_string("class_name", class),
            A::vector("version", &[1i32]).unwrap(),
            A::vector("extents", &[0i32, 0, 0, 1, 1, 1]).unwrap(),
            A::vector("data_window", &dw).unwrap(),
            A::vector("components", &[comps]).unwrap(),
        ]
    };
    let dir = std::env::temp_dir().join(format!("nimbus_f3d_hdr_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("hdr.f3d");
    let check = |bytes: Vec<u8>, at_open: bool, want: &str| {
        std::fs::write(&p, bytes).unwrap();
        let e = match io::open(&p) {
            Err(e) => {
                assert!(at_open, "{want}: refused at open: {e}");
                e
            }
            Ok(f) => f.load("density").unwrap_err(),
        };
        let s = e.to_string();
        assert!(s.contains(want), "{s} lacks '{want}'");
        assert!(s.contains("hdr.f3d"), "{s}");
    };
    // The valid base case loads.
    std::fs::write(&p, hand_made(layer("DenseField", [0, 0, 0, 1, 1, 1], 1), mapping(&ident))).unwrap();
    assert_eq!(io::open(&p).unwrap().load("density").unwrap().voxel_f64([1, 1, 1], 0), 0.5);
    // An 800 GB data window: refused by the voxel cap before allocating.
    check(
        hand_made(layer("DenseField", [0, 0, 0, 99_999, 99_999, 99_999], 1), mapping(&ident)),
        true,
        "more than",
    );
    // Data window larger than the stored data.
    check(hand_made(layer("DenseField", [0, 0, 0, 3, 3, 3], 1), mapping(&ident)), false, "expected 64");
    // Inverted box, bad components, unknown class.
    check(hand_made(layer("DenseField", [0, 0, 0, -5, 1, 1], 1), mapping(&ident)), true, "empty box");
    check(hand_made(layer("DenseField", [0, 0, 0, 1, 1, 1], 2), mapping(&ident)), true, "2 components");
    check(
        hand_made(layer("FancyField", [0, 0, 0, 1, 1, 1], 1), mapping(&ident)),
        true,
        "unsupported field class 'FancyField'",
    );
    // NaN and singular matrices, unknown mapping.
    let mut nan = ident;
    nan[5] = f64::NAN;
    check(hand_made(layer("DenseField", [0, 0, 0, 1, 1, 1], 1), mapping(&nan)), true, "NaN");
    check(hand_made(layer("DenseField", [0, 0, 0, 1, 1, 1], 1), mapping(&[0.0; 16])), true, "singular");
    check(
        hand_made(
            layer("DenseField", [0, 0, 0, 1, 1, 1], 1),
            vec![A::fixed_string("mapping_type", "WarpMapping")],
        ),
        true,
        "unknown mapping type 'WarpMapping'",
    );
    // Sparse header whose block table disagrees with its data window.
    let mut sp = layer("SparseField", [0, 0, 0, 1, 1, 1], 1);
    sp.push(A::vector("bits_per_component", &[32i32]).unwrap());
    sp.push(A::vector("block_order", &[4i32]).unwrap());
    sp.push(A::vector("block_res", &[1000i32, 1000, 1000]).unwrap());
    sp.push(A::vector("num_blocks", &[1_000_000_000i32]).unwrap());
    sp.push(A::vector("num_occupied_blocks", &[0i32]).unwrap());
    check(hand_made(sp, mapping(&ident)), true, "does not tile the data window");
    std::fs::remove_dir_all(&dir).ok();
}
