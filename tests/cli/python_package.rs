//! The Python package's pytest suite (`python/tests/`), run by
//! `scripts/test_python.sh`: a fresh virtual environment under the target
//! folder, `pip install ./python` (the wheel built with the test build's
//! profile and target folder, so the crates compiled for these tests are
//! reused), pytest installed from PyPI, then the tests, which compare the
//! package with this build's `nimbus` binary.
//!
//! Without `python3` and its `venv` module the test fails under CI (`CI`
//! set) and says so loudly elsewhere; it never passes silently in CI.

use std::path::Path;
use std::process::Command;

#[test]
fn python_package_pytest_suite() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let has_venv =
        Command::new("python3").args(["-c", "import venv, ensurepip"]).status().is_ok_and(|s| s.success());
    if !has_venv {
        let msg = "python3 with the venv and ensurepip modules is missing (Debian: python3-venv)";
        if std::env::var_os("CI").is_some() {
            panic!("{msg}");
        }
        eprintln!("\n*** SKIPPED python_package_pytest_suite: {msg} ***\n");
        return;
    }
    // The target folder of this build: the binary's folder is
    // TARGET/PROFILE.
    let bin = Path::new(env!("CARGO_BIN_EXE_nimbus"));
    let target = bin.parent().and_then(Path::parent).expect("the binary sits in TARGET/PROFILE");
    let out = Command::new("bash")
        .arg(root.join("scripts/test_python.sh"))
        .env("NIMBUS_BIN", bin)
        .env("CARGO_TARGET_DIR", target)
        .output()
        .expect("run scripts/test_python.sh");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    print!("{stdout}");
    eprint!("{stderr}");
    assert!(out.status.success(), "the Python package's tests failed:\n{stdout}\n{stderr}");
    assert!(stdout.contains(" passed"), "pytest ran no test:\n{stdout}");
}
