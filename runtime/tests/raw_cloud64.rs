//! The cloud64 `.raw` + `.json` reference loads as a dense field placed in
//! its world bounds: sampling at a voxel centre gives that voxel's raw
//! value; corrupt or mismatched data is refused with a clear error.

use crate::field_common;

use field_common::*;
use glam::{DVec3, Vec3};
use nimbus_runtime::field::{FieldKind, Interp, Precision};
use nimbus_runtime::io::{self, Format};

fn raw_values() -> Vec<f32> {
    let bytes = std::fs::read(reference("cloud64/density_64.raw")).unwrap();
    bytes.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect()
}

#[test]
fn cloud64_raw_loads_with_the_right_placement() {
    let file = io::open(reference("cloud64/density_64.raw")).unwrap();
    assert_eq!(file.format(), Format::Raw);
    let d = &file.fields()[0];
    assert_eq!(d.attribute, "density");
    assert_eq!((d.kind, d.precision, d.components), (FieldKind::Dense, Precision::F32, 1));
    let f = file.load("density").unwrap();
    let (lo, hi) = f.world_bounds(0.0);
    assert_eq!((lo, hi), ([-0.5; 3], [0.5; 3]));
    let raw = raw_values();
    assert_eq!(raw.len(), 64 * 64 * 64);
    let mut rng = Rng(1);
    let mut nonzero = 0;
    for n in 0..5000 {
        let ijk = if n < 8 {
            // The corners.
            [n & 1, (n >> 1) & 1, (n >> 2) & 1].map(|b| b * 63)
        } else {
            [0; 3].map(|_| (rng.next_u64() % 64) as i32)
        };
        let want = raw[((ijk[2] * 64 + ijk[1]) * 64 + ijk[0]) as usize];
        // Voxel space: exactly the stored value.
        let vs = Vec3::from_array(ijk.map(|v| v as f32 + 0.5));
        assert_eq!(f.sample(vs, Interp::Linear)[0].to_bits(), want.to_bits(), "{ijk:?}");
        // World space (the sidecar's formula): equal up to the rounding of
        // the world -> voxel transform.
        let w = DVec3::from_array(ijk.map(|i| -0.5 + (f64::from(i) + 0.5) / 64.0));
        let got = f.sample_world(w, 0.0, Interp::Linear)[0];
        assert!((got - want).abs() <= 1e-6, "{ijk:?}: {got} vs {want}");
        nonzero += usize::from(want != 0.0);
    }
    assert!(nonzero > 100, "the test must see real data, saw {nonzero} non-zero voxels");
    // The sidecar's mean, over every voxel.
    let dw = f.data_window();
    let mut sum = 0.0;
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                sum += f.voxel_f64([i, j, k], 0);
            }
        }
    }
    let mean = sum / (64.0 * 64.0 * 64.0);
    // The sidecar's mean differs from the exact f64 mean of the stored f32
    // values by ~2e-9 (it was accumulated differently): allow 1e-8.
    assert!((mean - 0.06543702632188797).abs() < 1e-8, "mean {mean}");
}

fn copy_fixture(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("nimbus_raw_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for ext in ["raw", "json"] {
        std::fs::copy(reference(&format!("cloud64/density_64.{ext}")), dir.join(format!("density_64.{ext}")))
            .unwrap();
    }
    dir
}

#[test]
fn corrupt_raw_data_is_refused_with_the_reason() {
    // One flipped bit: the sha256 check names the mismatch.
    let dir = copy_fixture("flip");
    let raw = dir.join("density_64.raw");
    let mut bytes = std::fs::read(&raw).unwrap();
    bytes[123_457] ^= 0x10;
    std::fs::write(&raw, &bytes).unwrap();
    let file = io::open(&raw).unwrap();
    let e = file.load("density").unwrap_err();
    assert!(e.to_string().contains("sha256 mismatch"), "{e}");
    assert!(e.to_string().contains("density_64.raw"), "{e}");
    // Truncated: the size check fires before anything is allocated.
    std::fs::write(&raw, &bytes[..1000]).unwrap();
    let e = io::open(&raw).unwrap().load("density").unwrap_err();
    assert!(e.to_string().contains("need 1048576"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_sidecars_are_refused() {
    let dir = copy_fixture("json");
    let json = dir.join("density_64.json");
    let good = std::fs::read_to_string(&json).unwrap();
    let cases = [
        (good.replace("\"float32\"", "\"complex64\""), "unsupported dtype"),
        (good.replacen("64,", "-64,", 1), "'dims'[0]"),
        (good.replacen("64,", "4000000000,", 1), "'dims'[0]"),
        (good.replace("\"world_bounds_max\"", "\"nope\""), "world_bounds_max"),
        ("{ not json".to_string(), "invalid JSON"),
    ];
    for (text, want) in cases {
        std::fs::write(&json, text).unwrap();
        let e = io::open(dir.join("density_64.raw")).unwrap_err();
        assert!(e.to_string().contains(want), "{e} lacks {want}");
        assert!(e.to_string().contains("density_64.json"), "{e}");
    }
    // Huge but individually valid dims: rejected by the voxel cap, not by an
    // allocation failure.
    std::fs::write(&json, good.replace("64,\n    64,\n    64", "100000,\n    100000,\n    100000")).unwrap();
    assert!(io::open(dir.join("density_64.raw")).is_err());
    std::fs::remove_dir_all(&dir).ok();
}
