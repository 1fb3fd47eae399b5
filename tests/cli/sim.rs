//! `nimbus sim` end to end: the shipped simulation frame of the ash example
//! (`examples/data/sim/ash.0040.vdb`) is what the binary writes, byte for
//! byte, at 2 threads (so the committed caches are reproducible and the
//! solver cannot drift from them unnoticed; the other shipped frames are
//! written by the same command with their preset, frame and resolution, and
//! take minutes rather than seconds); the frames read back with the five
//! grids; bad arguments give exit 2 and a message that names the problem,
//! and write nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn nimbus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).args(args).output().expect("run nimbus")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus-cli-sim-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn the_shipped_ash_frame_is_what_the_solver_writes() {
    let dir = tmp("ash");
    let out = dir.join("ash.$F4.vdb");
    let o = nimbus(&[
        "sim",
        "ash",
        "--res",
        "96",
        "--frames",
        "40-40",
        "--cutoff",
        "0.002",
        "--threads",
        "2",
        "-o",
        out.to_str().unwrap(),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    // Preroll frames are simulated, frame 40 alone is written.
    assert!(stderr.contains("frame -47/40") && stderr.contains("ash.0040.vdb"), "{stderr}");
    let written: Vec<_> = std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(written, vec![std::ffi::OsString::from("ash.0040.vdb")]);
    let fresh = std::fs::read(dir.join("ash.0040.vdb")).unwrap();
    let shipped = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/sim/ash.0040.vdb");
    let committed = std::fs::read(&shipped).unwrap();
    assert!(
        fresh == committed,
        "the regenerated ash frame ({} bytes) differs from {} ({} bytes): the solver or the writer \
         changed; if intended, regenerate every shipped frame (docs/sim.md) and commit them",
        fresh.len(),
        shipped.display(),
        committed.len()
    );
    let file = nimbus_runtime::io::open(dir.join("ash.0040.vdb")).unwrap();
    let mut names: Vec<&str> = file.fields().iter().map(|d| d.attribute.as_str()).collect();
    names.sort();
    assert_eq!(names, ["density", "flame", "fuel", "temperature", "vel"]);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_arguments_are_refused_with_a_reason_and_nothing_written() {
    let dir = tmp("bad");
    let p = |n: &str| dir.join(n).to_str().unwrap().to_string();
    let cases: Vec<(Vec<String>, &str)> = vec![
        (vec!["sim".into(), "lava".into()], "unknown preset `lava` (presets: fire, smoke, explosion, ash)"),
        (vec!["sim".into(), "fire".into(), "-o".into(), p("fire.vdb")], "has no frame token"),
        (vec!["sim".into(), "fire".into(), "-o".into(), p("fire.$F4.exr")], "must end in .vdb or .f3d"),
        (
            vec!["sim".into(), "fire".into(), "--frames".into(), "5-2".into(), "-o".into(), p("f.$F4.vdb")],
            "--frames 5-2",
        ),
        (
            vec!["sim".into(), "fire".into(), "--res".into(), "4".into(), "-o".into(), p("f.$F4.vdb")],
            "16..=1024",
        ),
        (
            vec!["sim".into(), "fire".into(), "--cutoff".into(), "NaN".into(), "-o".into(), p("f.$F4.vdb")],
            "--cutoff",
        ),
        // Refused before anything is allocated (it would need about 30 GiB).
        (
            vec!["sim".into(), "ash".into(), "--res".into(), "1024".into(), "-o".into(), p("a.$F4.vdb")],
            "at most 64 M cells",
        ),
    ];
    for (args, want) in cases {
        let a: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = nimbus(&a);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(stderr.contains(want), "{args:?}: {stderr}");
    }
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0, "something was written");
    std::fs::remove_dir_all(&dir).unwrap();
}
