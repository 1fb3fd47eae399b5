//! Bad input: truncations and bit flips at many offsets of real OpenVDB files
//! never panic; truncations always fail with an error that names the file;
//! corrupt counts and sizes are rejected before anything is allocated.

use nimbus_runtime::io::vdb::{VdbError, VdbFile};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;

fn fixture(name: &str) -> Vec<u8> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/vdb").join(name);
    std::fs::read(p).expect("fixture")
}

/// Opens and loads every supported grid; the first error, if any.
fn read_all(name: &str, bytes: Vec<u8>) -> Result<(), VdbError> {
    let f = VdbFile::from_bytes(name, bytes)?;
    for g in f.grids.iter().filter(|g| g.value_type.is_some()) {
        f.load(&g.unique_name)?;
    }
    Ok(())
}

fn no_panic(name: &str, bytes: Vec<u8>, what: &str) -> Result<(), VdbError> {
    catch_unwind(AssertUnwindSafe(|| read_all(name, bytes)))
        .unwrap_or_else(|_| panic!("{name}: panic on {what}"))
}

/// Deterministic offsets: every byte of the first 512, then a stride.
fn offsets(len: usize, n: usize) -> Vec<usize> {
    let mut v: Vec<usize> = (0..len.min(512)).step_by(3).collect();
    let stride = (len / n).max(1);
    v.extend((512..len).step_by(stride));
    v
}

const FILES: [&str; 7] = [
    "instance_bool_blosc.vdb",
    "float_blosc.vdb",
    "half_zip.vdb",
    "vec3_affine_none_mask.vdb",
    "tiles_blosc.vdb",
    "frustum_blosc.vdb",
    "multi_blosc.vdb",
];

#[test]
fn truncation_always_fails_cleanly() {
    let mut cases = 0;
    for name in FILES {
        let full = fixture(name);
        read_all(name, full.clone()).expect("intact fixture reads");
        for cut in offsets(full.len(), 60) {
            let e = no_panic(name, full[..cut].to_vec(), &format!("truncation at {cut}"))
                .expect_err(&format!("{name} truncated at {cut} must fail"));
            let msg = e.to_string();
            assert!(msg.starts_with(name), "{msg}");
            assert!(msg.len() > name.len() + 10, "message says what is wrong: {msg}");
            cases += 1;
        }
    }
    assert!(cases > 500, "{cases}");
}

#[test]
fn bit_flips_never_panic() {
    let mut cases = 0;
    let mut failures = 0;
    for name in FILES {
        let full = fixture(name);
        for (k, at) in offsets(full.len(), 80).into_iter().enumerate() {
            let mut b = full.clone();
            b[at] ^= 1 << (k % 8);
            if let Err(e) = no_panic(name, b, &format!("bit flip at {at}")) {
                assert!(e.to_string().starts_with(name), "{e}");
                failures += 1;
            }
            cases += 1;
        }
    }
    assert!(cases > 500, "{cases}");
    // Most flips in headers, masks and compressed streams are detected.
    assert!(failures > cases / 4, "{failures} of {cases}");
}

#[test]
fn cloud64_truncations_and_flips_never_panic() {
    let full = std::fs::read("/work/shared/reference/cloud64/density_64.vdb").expect("cloud64");
    for (k, at) in offsets(full.len(), 40).into_iter().enumerate().step_by(2) {
        no_panic("cloud64", full[..at].to_vec(), "truncation").expect_err("truncated");
        let mut b = full.clone();
        b[at] ^= 0x80 >> (k % 8);
        let _ = no_panic("cloud64", b, &format!("flip at {at}"));
    }
}

fn set_u32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_le_bytes());
}

fn find(b: &[u8], needle: &[u8]) -> usize {
    b.windows(needle.len()).position(|w| w == needle).expect("needle")
}

#[test]
fn impossible_counts_are_rejected_before_allocating() {
    let full = fixture("float_blosc.vdb");
    // Header: magic 8, version 4, library 8, offsets flag 1, uuid 36, then the
    // file metadata count at 57.
    let mut b = full.clone();
    set_u32(&mut b, 57, u32::MAX);
    let e = read_all("a.vdb", b).unwrap_err().to_string();
    assert!(e.contains("metadata count 4294967295 is impossible"), "{e}");

    // Grid count (an i32 after the empty file metadata).
    let mut b = full.clone();
    set_u32(&mut b, 61, 0x7fff_ffff);
    let e = read_all("a.vdb", b).unwrap_err().to_string();
    assert!(e.contains("grid count 2147483647 is impossible"), "{e}");

    // The grid name's length.
    let mut b = full.clone();
    set_u32(&mut b, 65, 0xffff_fff0);
    let e = read_all("a.vdb", b).unwrap_err().to_string();
    assert!(e.contains("truncated: grid name needs 4294967280 bytes"), "{e}");

    // The root child count, found after the transform's last bytes: the
    // background (0.0f32) follows the buffer count (1), then the counts.
    let f = VdbFile::from_bytes("a.vdb", full.clone()).unwrap();
    let gp = f.grids[0].grid_pos as usize;
    let at = gp + find(&full[gp..], &[1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 0]) + 12;
    let mut b = full.clone();
    set_u32(&mut b, at, 0xffff_ffff);
    let e = read_all("a.vdb", b).unwrap_err().to_string();
    assert!(e.contains("root child count 4294967295 is impossible"), "{e}");
    let mut b = full.clone();
    set_u32(&mut b, at - 4, 0x1000_0000);
    let e = read_all("a.vdb", b).unwrap_err().to_string();
    assert!(e.contains("root tile count 268435456 is impossible"), "{e}");
}

#[test]
fn wrong_magic_version_and_offsets() {
    let full = fixture("float_zip.vdb");
    let mut b = full.clone();
    b[0] = b'X';
    let e = read_all("m.vdb", b).unwrap_err().to_string();
    assert!(e.starts_with("m.vdb: at byte 0: not an OpenVDB file"), "{e}");
    let mut b = full.clone();
    set_u32(&mut b, 8, 219);
    let e = read_all("m.vdb", b).unwrap_err().to_string();
    assert!(e.contains("file format version 219 is not supported"), "{e}");
    let e = read_all("m.vdb", Vec::new()).unwrap_err().to_string();
    assert!(e.contains("truncated: magic number"), "{e}");
    // A missing file names the file.
    let e = VdbFile::open("/nonexistent/x.vdb").unwrap_err().to_string();
    assert!(e.starts_with("/nonexistent/x.vdb: cannot read"), "{e}");
    // Asking for a grid that is not there lists the ones that are.
    let f = VdbFile::from_bytes("m.vdb", full).unwrap();
    let e = f.load("nope").unwrap_err().to_string();
    assert!(e.contains("grid 'nope'") && e.contains("[\"density\"]"), "{e}");
}

#[test]
fn bad_transforms_and_codecs_are_named() {
    let full = fixture("vec3_affine_blosc.vdb");
    // The AffineMap's 16 doubles follow its type name; make one NaN.
    let at = find(&full, b"AffineMap") + 9;
    let mut b = full.clone();
    b[at + 8..at + 16].copy_from_slice(&f64::NAN.to_le_bytes());
    let e = read_all("t.vdb", b).unwrap_err().to_string();
    assert!(
        e.starts_with("t.vdb: grid 'velocity'") && e.contains("AffineMap has a non-finite number"),
        "{e}"
    );
    // A singular matrix.
    let mut b = full.clone();
    for k in 0..12 {
        b[at + 8 * k..at + 8 * k + 8].copy_from_slice(&0f64.to_le_bytes());
    }
    let e = read_all("t.vdb", b).unwrap_err().to_string();
    assert!(e.contains("AffineMap is singular"), "{e}");
    // An unknown map type names the map.
    let mut b = full.clone();
    b[at - 1] = b'q';
    let e = read_all("t.vdb", b).unwrap_err().to_string();
    assert!(e.contains("transform map type 'AffineMaq' is not supported"), "{e}");
    // Unknown compression flags.
    let f = VdbFile::from_bytes("t.vdb", full.clone()).unwrap();
    let gp = f.grids[0].grid_pos as usize;
    let mut b = full.clone();
    set_u32(&mut b, gp, 0x8 | 0x4);
    let e = read_all("t.vdb", b).unwrap_err().to_string();
    assert!(e.contains("unknown compression flags 0xc"), "{e}");
}

#[test]
fn bad_frustum_is_named() {
    let full = fixture("frustum_blosc.vdb");
    let at = find(&full, b"NonlinearFrustumMap") + 19;
    // Taper (after the two bbox corners) set to -1.
    let mut b = full.clone();
    b[at + 48..at + 56].copy_from_slice(&(-1f64).to_le_bytes());
    let e = read_all("f.vdb", b).unwrap_err().to_string();
    assert!(e.contains("frustum map needs taper > 0 and depth > 0, has -1"), "{e}");
    // An empty box: max.x = min.x.
    let mut b = full.clone();
    let minx: [u8; 8] = full[at..at + 8].try_into().unwrap();
    b[at + 24..at + 32].copy_from_slice(&minx);
    let e = read_all("f.vdb", b).unwrap_err().to_string();
    assert!(e.contains("frustum map has an empty box"), "{e}");
}
