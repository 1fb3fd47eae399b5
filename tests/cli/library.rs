//! End-to-end tests of the shader library and the TD workflow:
//! `nimbus test-shaders` on the library's own tests and on a deliberately
//! failing one, the library shaders' behaviour through `nimbus shade`
//! (interpreter and JIT), `nimbus proxy` on cloud64, and the generated
//! builtin reference in `docs/shaders.md` (a golden check:
//! `NIMBUS_BLESS=1` rewrites it; review the diff).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::DVec3;

fn nimbus(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).args(args).output().expect("run nimbus")
}

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus-cli-library-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

// ---------------------------------------------------------------- test-shaders

#[test]
fn the_library_shader_tests_pass_in_both_engines() {
    let dir = repo().join("shaders/tests");
    let out = nimbus(&["test-shaders", dir.to_str().unwrap(), "-v"]);
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "stdout:\n{stdout}\nstderr:\n{}", text(&out.stderr));
    let files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with("_test.osl"))
        .collect();
    assert!(files.len() >= 4, "{files:?}");
    for f in &files {
        assert!(stdout.lines().any(|l| l.starts_with("ok   ") && l.contains(f.as_str())), "{f}:\n{stdout}");
    }
    let summary = stdout.lines().last().unwrap();
    assert!(summary.starts_with(&format!(
        "test-shaders: {} files, {} passed, 0 failed;",
        files.len(),
        files.len()
    )));
    // Thousands of checks ran (the range tests loop over hundreds of points).
    let checks: u64 = summary.split("; ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(checks > 5000, "{summary}");
}

const FAILING: &str = r#"#include "nimbus_test.h"
#include "nimbus_effects.h"

// test-point: 0,0,0
// test-point: 20,0,0

shader bad_test(NIMBUS_TEST_OUTPUTS)
{
    CHECK(1 == 1);
    CHECK_CLOSE(nimbus_gain(0.25, 0.5), 1.0, 1e-6);
    for (int i = 0; i < 5; i++)
        CHECK_RANGE(i * 1.0, 0.0, 2.0);
    CHECK_EQUAL(color(1, 2, 3), color(1, 2, 4));
    CHECK(P[0] > 10);
}
"#;

#[test]
fn a_failing_test_reports_each_check_with_its_location_and_values() {
    let dir = temp_dir("failing");
    std::fs::write(dir.join("bad_test.osl"), FAILING).unwrap();
    std::fs::write(
        dir.join("good_test.osl"),
        "#include \"nimbus_test.h\"\nshader good_test(NIMBUS_TEST_OUTPUTS) { CHECK(2 > 1); }\n",
    )
    .unwrap();
    let out = nimbus(&["test-shaders", dir.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "stdout:\n{stdout}\nstderr:\n{}", text(&out.stderr));
    let bad = dir.join("bad_test.osl").display().to_string();
    let at0 = "at P = (0 0 0), time = 0";
    let at20 = "at P = (20 0 0), time = 0";
    let expect = [
        format!("{bad}:10: CHECK_CLOSE failed: got 0.25, expected 1 {at0}"),
        "    | CHECK_CLOSE(nimbus_gain(0.25, 0.5), 1.0, 1e-6);".to_string(),
        format!("{bad}:12: CHECK_RANGE failed: got 3, outside [0, 2] (2 times) {at0}"),
        format!("{bad}:13: CHECK_EQUAL failed: got (1 2 3), expected (1 2 4) {at0}"),
        format!("{bad}:14: CHECK failed {at0}"),
        "    | CHECK(P[0] > 10);".to_string(),
        format!("{bad}:10: CHECK_CLOSE failed: got 0.25, expected 1 {at20}"),
    ];
    for e in &expect {
        assert!(stdout.lines().any(|l| l == e), "missing line {e:?} in:\n{stdout}");
    }
    // Line 14 passes at x = 20: only the first point reports it.
    assert_eq!(stdout.matches(":14: CHECK failed").count(), 1, "{stdout}");
    // 9 checks per point; 5 failures at the first point, 4 at the second.
    assert!(stdout.contains(&format!("FAIL {bad} (9 of 18 checks failed)")), "{stdout}");
    assert!(stdout.ends_with("test-shaders: 2 files, 1 passed, 1 failed; 19 checks, 9 failed\n"), "{stdout}");
}

#[test]
fn non_tests_and_empty_folders_are_errors() {
    let dir = temp_dir("nontest");
    let out = nimbus(&["test-shaders", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("no `*_test.osl` files"), "{}", text(&out.stderr));

    std::fs::write(dir.join("plain_test.osl"), "shader plain_test(output float x = 1) { x = 2; }\n").unwrap();
    std::fs::write(dir.join("point_test.osl"), "// test-point: 1,2\nshader point_test() {}\n").unwrap();
    std::fs::write(dir.join("syntax_test.osl"), "shader syntax_test( {\n").unwrap();
    let out = nimbus(&["test-shaders", dir.to_str().unwrap()]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stdout.contains(
            "the shader has no output `nimbus_checks`; declare its parameters as NIMBUS_TEST_OUTPUTS"
        ),
        "{stdout}"
    );
    assert!(stdout.contains("point_test.osl:1: bad test-point: `1,2` has 2 numbers, not 3"), "{stdout}");
    assert!(stdout.contains("syntax_test.osl: does not compile"), "{stdout}");
    assert!(stdout.ends_with("test-shaders: 3 files, 0 passed, 3 failed; 0 checks, 0 failed\n"), "{stdout}");
}

// ------------------------------------------------- library shaders via shade

/// Runs `nimbus shade` on a library shader at points, with params, in the
/// JIT and the interpreter; asserts both agree and returns the JSON lines.
fn shade(shader: &str, points: &[[f32; 3]], params: &[&str]) -> Vec<serde_json::Value> {
    let file = repo().join("shaders/lib").join(shader);
    let mut args = vec!["shade".to_string(), file.display().to_string(), "--json".into()];
    for p in points {
        args.push(format!("--at={},{},{}", p[0], p[1], p[2]));
    }
    for p in params {
        args.push("--param".into());
        args.push(p.to_string());
    }
    let run = |extra: &[&str]| {
        let mut a: Vec<&str> = args.iter().map(String::as_str).collect();
        a.extend(extra);
        let out = nimbus(&a);
        assert!(out.status.success(), "{shader}: {}", text(&out.stderr));
        text(&out.stdout)
    };
    let jit = run(&[]);
    assert_eq!(jit, run(&["--interp"]), "{shader}: JIT and interpreter disagree");
    jit.lines().map(|l| serde_json::from_str(l).unwrap()).collect()
}

fn out_f(v: &serde_json::Value, name: &str) -> f64 {
    v["outputs"][name].as_f64().unwrap_or_else(|| panic!("no float output {name} in {v}"))
}

fn out_c(v: &serde_json::Value, path: &[&str]) -> [f64; 3] {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    let a = x.as_array().unwrap_or_else(|| panic!("no triple at {path:?} in {v}"));
    [0, 1, 2].map(|i| a[i].as_f64().unwrap())
}

fn lum(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

#[test]
fn ground_fog_density_falls_with_height() {
    let pts: Vec<[f32; 3]> = (0..12).map(|i| [0.3, 0.5 * i as f32, -0.2]).collect();
    let rows = shade("ground_fog.osl", &pts, &["noise_amount=0", "falloff=1.5", "base_density=0.8"]);
    for (i, w) in rows.windows(2).enumerate() {
        assert!(out_f(&w[1], "density") < out_f(&w[0], "density"), "height step {i}");
    }
    // Without breakup the density is base * e^(-h / falloff).
    assert!((out_f(&rows[3], "density") - 0.8 * (-1.5f64 / 1.5).exp()).abs() < 1e-6);
    // With breakup it stays within [0, base_density] and still falls on average.
    let rows = shade("ground_fog.osl", &pts, &[]);
    assert!(rows.iter().all(|r| (0.0..=0.5).contains(&out_f(r, "density"))));
    assert!(out_f(&rows[11], "height_term") < out_f(&rows[0], "height_term"));
}

#[test]
fn fire_ramp_emission_rises_with_heat_and_fuel() {
    let mut prev = -1.0;
    for i in 0..=10 {
        let heat = format!("heat={}", i as f32 / 10.0);
        let row = &shade("fire_ramp.osl", &[[0.0; 3]], &[&heat])[0];
        let l = lum(out_c(row, &["outputs", "Le"]));
        assert!(l > prev, "heat {i}/10: {l} <= {prev}");
        prev = l;
    }
    // At heat 1 (max_kelvin) the luminance is the intensity.
    assert!((prev - 4.0).abs() < 1e-3, "{prev}");
    let without = lum(out_c(&shade("fire_ramp.osl", &[[0.0; 3]], &["heat=0.4"])[0], &["outputs", "Le"]));
    let with =
        lum(out_c(&shade("fire_ramp.osl", &[[0.0; 3]], &["heat=0.4", "fuel=0.5"])[0], &["outputs", "Le"]));
    assert!(with > without);
    // Full density coupling with no density: no emission.
    let row = &shade("fire_ramp.osl", &[[0.0; 3]], &["heat=1", "density=0", "density_coupling=1"])[0];
    assert_eq!(out_c(row, &["outputs", "Le"]), [0.0; 3]);
}

#[test]
fn smoke_remap_threshold_zeroes_density_below_it() {
    for d in ["0", "0.01", "0.05"] {
        let row = &shade("smoke_remap.osl", &[[0.0; 3]], &[&format!("density={d}"), "threshold=0.05"])[0];
        assert_eq!(out_f(row, "result"), 0.0, "density {d}");
    }
    let row = &shade("smoke_remap.osl", &[[0.0; 3]], &["density=0.525", "threshold=0.05", "scale=2"])[0];
    assert!((out_f(row, "result") - 1.0).abs() < 1e-5);
    // Outside the bounds: nothing; albedo and extinction give the coefficients.
    let row = &shade(
        "smoke_remap.osl",
        &[[3.0, 0.0, 0.0]],
        &["density=1", "bounds_min=-1", "bounds_max=1", "albedo=0.25", "extinction=8"],
    )[0];
    assert_eq!(out_f(row, "result"), 0.0);
    assert_eq!(out_c(row, &["outputs", "scattering_color"]), [2.0; 3]);
    assert_eq!(out_c(row, &["outputs", "absorption_color"]), [6.0; 3]);
}

#[test]
fn bounded_fogs_are_zero_outside_their_shapes() {
    let inside = [0.1f32, 0.2, -0.1];
    let outside = [[1.5f32, 0.0, 0.0], [0.0, -1.2, 0.0], [0.0, 0.0, 3.0]];
    for shader in ["fog_box.osl", "fog_sphere.osl"] {
        let mut pts = vec![inside];
        pts.extend(outside);
        let rows = shade(shader, &pts, &[]);
        assert!(out_f(&rows[0], "density") > 0.0, "{shader} inside");
        assert_eq!(out_f(&rows[0], "mask"), 1.0, "{shader} deep inside");
        for r in &rows[1..] {
            assert_eq!(out_f(r, "density"), 0.0, "{shader} at {}", r["P"]);
        }
    }
}

#[test]
fn explosion_glows_when_hot_and_is_dark_soot_when_warm() {
    let cold = &shade("explosion.osl", &[[0.0; 3]], &["density=1", "heat=0"])[0];
    let warm = &shade("explosion.osl", &[[0.0; 3]], &["density=1", "heat=0.45"])[0];
    let hot = &shade("explosion.osl", &[[0.0; 3]], &["density=1", "heat=1"])[0];
    assert_eq!(out_c(cold, &["Ci", "emission"]), [0.0; 3]);
    assert!(lum(out_c(hot, &["Ci", "emission"])) > 1.0);
    let albedo = |r: &serde_json::Value| {
        let s = lum(out_c(r, &["Ci", "sigma_s"]));
        s / (s + lum(out_c(r, &["Ci", "sigma_a"])))
    };
    // Extinction is density * extinction whatever the heat; albedo drops as it heats.
    for r in [cold, warm, hot] {
        let t = lum(out_c(r, &["Ci", "sigma_s"])) + lum(out_c(r, &["Ci", "sigma_a"]));
        assert!((t - 4.0).abs() < 1e-4, "{t}");
    }
    assert!((albedo(cold) - 0.6).abs() < 1e-5);
    assert!(albedo(warm) < albedo(cold) && albedo(hot) < 0.06);
    // Below the density threshold there is no smoke; with full density
    // coupling the fire needs smoke to glow, with none it glows anyway.
    let empty = &shade("explosion.osl", &[[0.0; 3]], &["density=0.005", "heat=1", "density_coupling=1"])[0];
    assert_eq!(out_c(empty, &["Ci", "sigma_a"]), [0.0; 3]);
    assert_eq!(out_c(empty, &["Ci", "sigma_s"]), [0.0; 3]);
    assert_eq!(out_c(empty, &["Ci", "emission"]), [0.0; 3]);
    let flame = &shade("explosion.osl", &[[0.0; 3]], &["density=0", "heat=1", "density_coupling=0"])[0];
    assert!(lum(out_c(flame, &["Ci", "emission"])) > 1.0);
}

#[test]
fn ash_is_dark_and_strongly_absorbing_with_noise_breakup() {
    let pts: Vec<[f32; 3]> =
        (0..16).map(|i| [0.37 * i as f32, 3.0 + 0.11 * i as f32, -0.23 * i as f32]).collect();
    let rows = shade("ash_cloud.osl", &pts, &["hole_amount=0.8"]);
    let mut breakups = Vec::new();
    for r in &rows {
        let s = out_c(r, &["Ci", "sigma_s"]);
        let a = out_c(r, &["Ci", "sigma_a"]);
        if lum(s) + lum(a) > 0.0 {
            assert!(lum(s) / (lum(s) + lum(a)) < 0.15, "ash too bright at {}", r["P"]);
        }
        let b = out_f(r, "breakup");
        assert!((0.0..=2.0).contains(&b));
        breakups.push(b);
    }
    let spread =
        breakups.iter().cloned().fold(f64::MIN, f64::max) - breakups.iter().cloned().fold(f64::MAX, f64::min);
    assert!(spread > 0.2, "no breakup: {breakups:?}");
}

// ------------------------------------------------------------------- proxy

/// The boxes of an OBJ written by `nimbus proxy`: 8 vertices and 6 faces each.
fn read_obj(path: &Path) -> Vec<([DVec3; 8], Vec<[usize; 4]>)> {
    let obj = std::fs::read_to_string(path).unwrap();
    let mut verts = Vec::new();
    let mut faces = Vec::new();
    for l in obj.lines() {
        if let Some(v) = l.strip_prefix("v ") {
            let c: Vec<f64> = v.split(' ').map(|x| x.parse().unwrap()).collect();
            verts.push(DVec3::new(c[0], c[1], c[2]));
        } else if let Some(f) = l.strip_prefix("f ") {
            let c: Vec<usize> = f.split(' ').map(|x| x.parse::<usize>().unwrap() - 1).collect();
            faces.push([c[0], c[1], c[2], c[3]]);
        }
    }
    assert_eq!(verts.len() * 6, faces.len() * 8);
    (0..verts.len() / 8)
        .map(|b| {
            let c: [DVec3; 8] = std::array::from_fn(|k| verts[8 * b + k]);
            let f = faces[6 * b..6 * b + 6].iter().map(|f| f.map(|i| i - 8 * b)).collect();
            (c, f)
        })
        .collect()
}

fn inside(c: &[DVec3; 8], faces: &[[usize; 4]], w: DVec3) -> bool {
    faces.iter().all(|f| {
        let [a, b, cc, d] = f.map(|i| c[i]);
        let n = ((b - a).cross(cc - a) + (cc - a).cross(d - a)).normalize();
        n.dot(w - a) <= 1e-9
    })
}

#[test]
fn proxy_of_cloud64_covers_every_voxel_and_matches_the_occupied_blocks() {
    let vdb = repo().join("examples/data/cloud64_density.vdb");
    let dir = temp_dir("proxy");
    let obj = dir.join("cloud.obj");
    let out = nimbus(&["proxy", vdb.to_str().unwrap(), "-o", obj.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("boxes from"), "{}", text(&out.stdout));
    let boxes = read_obj(&obj);

    // The same field through the runtime: the blocks holding a non-zero
    // voxel, found by brute force over every voxel.
    let file = nimbus_runtime::io::open(&vdb).unwrap();
    let field = file.load("density").unwrap();
    let stats = field.stats();
    let at = field.mapping_at(0.0);
    let side = 1i64 << stats.order();
    let dw = field.data_window();
    let mut blocks = std::collections::BTreeSet::new();
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                if field.voxel_f64([i, j, k], 0) != 0.0 {
                    blocks.insert(stats.block_of_voxel([i, j, k]).unwrap());
                }
            }
        }
    }
    let occupied = blocks.len();
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for b in &blocks {
        for k in 0..8 {
            let v: [f64; 3] = std::array::from_fn(|a| {
                let o = i64::from(stats.origin()[a]) + i64::from(b[a]) * side;
                let e = if k >> a & 1 == 1 { (o + side).min(i64::from(dw.max[a]) + 1) } else { o };
                e as f64
            });
            let w = at.voxel_to_world(DVec3::from(v));
            lo = lo.min(w);
            hi = hi.max(w);
        }
    }
    assert!(occupied > 0 && boxes.len() < occupied, "{} boxes for {occupied} blocks", boxes.len());
    assert!(
        text(&out.stdout).contains(&format!("boxes from {occupied} occupied blocks")),
        "{}",
        text(&out.stdout)
    );
    let (mut plo, mut phi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for (c, _) in &boxes {
        for p in c {
            plo = plo.min(*p);
            phi = phi.max(*p);
        }
    }
    let tol = 1e-9 * (hi - lo).length();
    assert!(
        (plo - lo).abs().max_element() <= tol && (phi - hi).abs().max_element() <= tol,
        "{plo} {phi} vs {lo} {hi}"
    );

    // Every non-zero voxel's centre lies inside some box.
    let mut n = 0;
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                if field.voxel_f64([i, j, k], 0) == 0.0 {
                    continue;
                }
                let w = at.voxel_to_world(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5));
                assert!(boxes.iter().any(|(c, f)| inside(c, f, w)), "voxel {i} {j} {k} outside the proxy");
                n += 1;
            }
        }
    }
    assert!(n > 10_000, "{n} voxels");
}

#[test]
fn proxy_errors_name_the_file_and_the_field() {
    let vdb = repo().join("examples/data/cloud64_density.vdb");
    let dir = temp_dir("proxy-err");
    let obj = dir.join("p.obj");
    let out = nimbus(&["proxy", vdb.to_str().unwrap(), "--field", "nope", "-o", obj.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains("cloud64_density.vdb") && err.contains("nope") && err.contains("no such field"),
        "{err}"
    );
    assert!(!obj.exists());
    let missing = dir.join("missing.vdb");
    let out = nimbus(&["proxy", missing.to_str().unwrap(), "-o", obj.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("missing.vdb"), "{}", text(&out.stderr));
}

// ------------------------------------------------------- builtin reference

/// The builtin reference section of docs/shaders.md, from the one table.
fn builtin_reference() -> String {
    use nimbus_lang::builtins::{CLOSURES, RENDERER_QUERIES, TABLE, UNSUPPORTED};
    let mut s = String::new();
    s.push_str("### Functions\n\n");
    let shown = TABLE.iter().filter(|b| !b.name.starts_with("__")).count();
    s.push_str(&format!("{shown} functions, with every overload.\n\n"));
    // `__`-names are the compiler's own (the derivative pass emits them).
    for b in TABLE.iter().filter(|b| !b.name.starts_with("__")) {
        let sigs: Vec<String> =
            b.overloads.iter().map(|o| format!("`{} {}({})`", o.ret, b.name, o.params.join(", "))).collect();
        s.push_str(&format!("- **{}**: {}\n", b.name, sigs.join("; ")));
    }
    s.push_str("\n### Closures\n\n");
    for (name, _, params) in CLOSURES {
        s.push_str(&format!("- `closure color {name}({})`\n", params.join(", ")));
    }
    s.push_str("\n### Renderer queries\n\nEach call is its answer in every volume sample.\n\n");
    s.push_str("| query | answer | why |\n|---|---|---|\n");
    for q in RENDERER_QUERIES {
        s.push_str(&format!(
            "| `{} {}({})` | {} | {} |\n",
            q.ret,
            q.name,
            q.params.join(", "),
            q.value,
            q.why
        ));
    }
    s.push_str("\n### Not supported\n\n| name | why, and what to do instead |\n|---|---|\n");
    for (name, why) in UNSUPPORTED {
        s.push_str(&format!("| `{name}` | {why} |\n"));
    }
    s
}

#[test]
fn the_builtin_reference_in_the_docs_is_up_to_date() {
    const BEGIN: &str = "<!-- BEGIN GENERATED BUILTINS -->\n";
    const END: &str = "<!-- END GENERATED BUILTINS -->";
    let path = repo().join("docs/shaders.md");
    let doc = std::fs::read_to_string(&path).unwrap();
    let (head, rest) = doc.split_once(BEGIN).expect("begin marker");
    let (_, tail) = rest.split_once(END).expect("end marker");
    let want = format!("{head}{BEGIN}{}{END}{tail}", builtin_reference());
    if std::env::var_os("NIMBUS_BLESS").is_some() {
        std::fs::write(&path, &want).unwrap();
        return;
    }
    assert!(
        doc == want,
        "docs/shaders.md's builtin reference is out of date with lang/src/builtins.rs; \
         run NIMBUS_BLESS=1 cargo test -p nimbus --test cli library:: and review the diff"
    );
}

#[test]
fn animated_noise_advects_with_velocity_and_evolves_with_time() {
    let shader = repo().join("shaders/lib/fbm_fog.osl").display().to_string();
    let run = |at: &str, time: &str, params: &[&str]| {
        let mut args = vec!["shade", shader.as_str(), "--json", "--at", at, "--time", time];
        for p in params {
            args.extend(["--param", p]);
        }
        let out = nimbus(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let v: serde_json::Value = serde_json::from_str(text(&out.stdout).trim()).unwrap();
        out_f(&v, "density")
    };
    // Pure advection: the pattern at (p, t) is the pattern at (p - v t, 0).
    let moved = run("1.5,0.25,-0.5", "2", &["velocity=0.5,0,0.25"]);
    let still = run("0.5,0.25,-1", "0", &["velocity=0.5,0,0.25"]);
    assert!((moved - still).abs() < 1e-6, "{moved} vs {still}");
    // Evolution changes the pattern in place; frozen, time changes nothing.
    assert_eq!(run("0.3,0.2,0.1", "0", &[]), run("0.3,0.2,0.1", "3", &[]));
    assert_ne!(run("0.3,0.2,0.1", "0", &["evolution=1"]), run("0.3,0.2,0.1", "3", &["evolution=1"]));
}
