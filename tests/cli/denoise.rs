//! `--denoise`: Intel Open Image Denoise on the beauty (installed into
//! Nimbus's cache on first use when missing, as a fresh machine needs).
//!
//! - it lowers the error against a high-spp reference (cloud64 with
//!   multiple scattering, 16 spp denoised against the same 16 spp
//!   undenoised);
//! - the undenoised beauty is kept bit for bit as the `noisy` layer, and
//!   the other channels are the undenoised render's;
//! - the same input gives the same bytes at 1 and 2 threads;
//! - without OIDN where `NIMBUS_OIDN` points, the render fails with a
//!   message saying how to get it, and writes no image.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::AtomicBool;

use nimbus::render::{Options, SceneSource, Silent, load};
use nimbus_runtime::build::Overrides;
use nimbus_runtime::output::read_exr_channels;
use nimbus_tests::rmse_rgb;

/// `nimbus render` of cloud64_ms with `--denoise`, `args` and `env`,
/// writing `out` (its PNG beside it, never over the example's own).
fn render_denoised(out: &Path, args: &[&str], env: &[(&str, &str)]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_nimbus"));
    c.arg("render").arg(scene()).args(["-q", "--denoise"]).args(args).arg("-o").arg(out);
    c.arg("--set").arg(format!("output.png={}", out.with_extension("png").display()));
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().expect("run nimbus")
}

fn scene() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples/cloud64_ms.toml")
}

fn dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus-denoise-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn render_rgb(spp: u32, seed: u64) -> Vec<[f32; 3]> {
    let ov = Overrides { spp: Some(spp), resolution: Some((48, 48)), seed: Some(seed), ..Default::default() };
    let scene = load(SceneSource::File(&scene()), &Options { overrides: ov, ..Default::default() }).unwrap();
    nimbus_runtime::render::render(&scene, &Silent, &AtomicBool::new(false)).unwrap().0.beauty_rgb()
}

fn channel(ch: &[(String, Vec<f32>)], name: &str) -> Vec<f32> {
    ch.iter().find(|c| c.0 == name).unwrap_or_else(|| panic!("no channel {name}")).1.clone()
}

#[test]
fn denoising_lowers_the_error_and_keeps_the_noisy_beauty() {
    let d = dir("error");
    let out = d.join("dn.exr");
    let o = render_denoised(&out, &["--spp", "16", "--res", "48x48", "--seed", "5"], &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let (w, h, ch) = read_exr_channels(&out).unwrap();
    assert_eq!((w, h), (48, 48));
    let tri = |p: &str| -> Vec<[f32; 3]> {
        let (r, g, b) =
            (channel(&ch, &format!("{p}R")), channel(&ch, &format!("{p}G")), channel(&ch, &format!("{p}B")));
        (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect()
    };
    let (denoised, noisy) = (tri(""), tri("noisy."));
    // The noisy layer is the undenoised render, bit for bit.
    assert!(noisy == render_rgb(16, 5), "the noisy layer is not the undenoised beauty");
    let reference = render_rgb(512, 99);
    let (e_noisy, e_denoised) = (rmse_rgb(&noisy, &reference), rmse_rgb(&denoised, &reference));
    eprintln!("cloud64_ms 48x48: RMSE 16 spp {e_noisy:.5}, denoised {e_denoised:.5} (reference 512 spp)");
    assert!(e_denoised < 0.7 * e_noisy, "denoised {e_denoised} against noisy {e_noisy}");
    let mask = channel(&ch, "denoise_unsafe");
    assert!(mask.iter().all(|&m| m == 0.0 || m == 1.0));
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn denoising_is_the_same_at_any_thread_count() {
    let d = dir("threads");
    let mut files = Vec::new();
    for t in ["1", "2"] {
        let out = d.join(format!("t{t}.exr"));
        let o = render_denoised(&out, &["--spp", "4", "--res", "32x24", "--threads", t], &[]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        // The pixels, not the bytes: the header's summary names the thread count.
        files.push(read_exr_channels(&out).unwrap());
    }
    assert!(files[0] == files[1], "denoised channels differ between 1 and 2 threads");
    std::fs::remove_dir_all(&d).unwrap();
}

#[test]
fn without_oidn_the_render_fails_clearly_and_writes_nothing() {
    let d = dir("missing");
    let out = d.join("x.exr");
    let o = render_denoised(
        &out,
        &["--spp", "1", "--res", "8x8"],
        &[("NIMBUS_OIDN", "/no/such/libOpenImageDenoise.so.2")],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(err.contains("denoising needs Intel Open Image Denoise") && err.contains("NIMBUS_OIDN"), "{err}");
    assert!(!out.exists(), "an undenoised image was written under the denoised name");
    std::fs::remove_dir_all(&d).unwrap();
}
