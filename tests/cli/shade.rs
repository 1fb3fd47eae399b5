//! End-to-end tests of `nimbus shade`, running the built binary.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value as Json;

/// A fresh folder for one test's files (removed at the end if the test
/// passes; left for inspection otherwise).
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> TempDir {
        let p = std::env::temp_dir().join(format!("nimbus-shade-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).unwrap();
        TempDir(p)
    }
    fn write(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

fn shade(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).arg("shade").args(args).output().expect("run nimbus")
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json_lines(o: &Output) -> Vec<Json> {
    assert_eq!(o.status.code(), Some(0), "stderr: {}", stderr(o));
    stdout(o).lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}"))).collect()
}

fn f(v: &Json) -> f32 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")) as f32
}

fn triple(v: &Json) -> [f32; 3] {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    assert_eq!(a.len(), 3, "{v}");
    [f(&a[0]), f(&a[1]), f(&a[2])]
}

const LINEAR: &str = "volume linear(float p = 1.0, output float o = 0.0, output color c = 0.0)\n\
{\n    o = P[0] * 2 + p;\n    c = color(P[1], time, p);\n    Ci = emission() * c;\n}\n";

fn root_volume() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/lib/root_volume.osl")
}

#[test]
fn exact_outputs_at_points_jit_and_interp() {
    let dir = TempDir::new("exact");
    let file = dir.write("linear.osl", LINEAR);
    let file = file.to_str().unwrap();
    for engine in [&[][..], &["--interp"][..]] {
        let mut args =
            vec![file, "--json", "--at", "1,2,3", "--at", "0.5,-4,0", "--param", "p=0.25", "--time", "0.75"];
        args.extend_from_slice(engine);
        let lines = json_lines(&shade(&args));
        assert_eq!(lines.len(), 2, "{engine:?}");
        // o = P[0] * 2 + p: exact in f32 for these inputs.
        assert_eq!(f(&lines[0]["outputs"]["o"]), 2.25, "{engine:?}");
        assert_eq!(f(&lines[1]["outputs"]["o"]), 1.25, "{engine:?}");
        assert_eq!(triple(&lines[0]["P"]), [1.0, 2.0, 3.0]);
        assert_eq!(triple(&lines[1]["outputs"]["c"]), [-4.0, 0.75, 0.25], "{engine:?}");
        // The emission closure carries c; nothing scatters or absorbs.
        assert_eq!(triple(&lines[0]["Ci"]["emission"]), [2.0, 0.75, 0.25], "{engine:?}");
        assert_eq!(triple(&lines[0]["Ci"]["sigma_a"]), [0.0; 3]);
        assert_eq!(triple(&lines[0]["Ci"]["sigma_s"]), [0.0; 3]);
        assert_eq!(lines[0]["Ci"]["lobes"].as_array().map(Vec::len), Some(0));
    }
}

#[test]
fn defaults_without_points_run_once_at_origin() {
    let dir = TempDir::new("defaults");
    let file = dir.write("linear.osl", LINEAR);
    let lines = json_lines(&shade(&[file.to_str().unwrap(), "--json"]));
    assert_eq!(lines.len(), 1);
    assert_eq!(triple(&lines[0]["P"]), [0.0; 3]);
    assert_eq!(f(&lines[0]["outputs"]["o"]), 1.0);
}

#[test]
fn root_volume_jit_and_interp_agree_with_the_analytic_sample() {
    let file = root_volume();
    let file = file.to_str().unwrap();
    let common = [
        file,
        "--json",
        "--at",
        "0,0,0",
        "--at",
        "1.5,-2,3",
        "--at",
        "-7,0.25,100",
        "--param",
        "density=2",
        "--param",
        "anisotropy=0.3",
        "--param",
        "emission=0.5,1,2",
    ];
    let jit = json_lines(&shade(&common));
    let mut interp_args = common.to_vec();
    interp_args.push("--interp");
    let interp = json_lines(&shade(&interp_args));
    assert_eq!(jit.len(), 3);
    // The JIT promises bit-equal results with the interpreter.
    assert_eq!(jit, interp);
    for line in &jit {
        let ci = &line["Ci"];
        let sa = 0.1f32 * 2.0;
        let ss = 0.8f32 * 2.0;
        assert_eq!(triple(&ci["sigma_a"]), [sa; 3]);
        assert_eq!(triple(&ci["sigma_s"]), [ss; 3]);
        assert_eq!(triple(&ci["emission"]), [0.5, 1.0, 2.0]);
        let lobes = ci["lobes"].as_array().unwrap();
        assert_eq!(lobes.len(), 1, "{ci}");
        assert_eq!(triple(&lobes[0]["sigma_s"]), [ss; 3]);
        assert_eq!(f(&lobes[0]["g"]), 0.3);
        assert_eq!(triple(&line["outputs"]["sigma_t_out"]), [ss + sa; 3]);
    }
}

#[test]
fn bad_params_are_usage_errors() {
    let dir = TempDir::new("badparam");
    let file = dir.write("linear.osl", LINEAR);
    let file = file.to_str().unwrap();

    let o = shade(&[file, "--param", "nope=1"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("no parameter `nope`") && e.contains("p, o, c"), "{e}");

    let o = shade(&[file, "--param", "p=abc"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("--param p") && e.contains("`abc`") && e.contains("float"), "{e}");

    let o = shade(&[file, "--param", "c=1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("color"), "{}", stderr(&o));

    let o = shade(&[file, "--param", "p"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("NAME=VALUE"), "{}", stderr(&o));

    let o = shade(&[file, "--at", "1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("three numbers"), "{}", stderr(&o));

    let o = shade(&[file, "--grid", "0", "3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--grid 0 3"), "{}", stderr(&o));
}

#[test]
fn triple_and_int_params_parse_by_type() {
    let dir = TempDir::new("types");
    let file = dir.write(
        "types.osl",
        "volume types(int n = 0, color k = 0, float a[3] = {0, 0, 0}, string s = \"\",\n\
         output float o = 0, output float len = 0)\n\
         {\n    o = n + k[1] + a[2];\n    len = s == \"hello\" ? 5 : 1;\n}\n",
    );
    let file = file.to_str().unwrap();
    for engine in [&[][..], &["--interp"][..]] {
        let mut args = vec![file, "--json", "--param", "n=3", "--param", "k=0.5", "--param", "a=1,2,4"];
        args.extend(["--param", "s=hello"]);
        args.extend_from_slice(engine);
        let lines = json_lines(&shade(&args));
        assert_eq!(f(&lines[0]["outputs"]["o"]), 7.5, "{engine:?}");
        assert_eq!(f(&lines[0]["outputs"]["len"]), 5.0, "{engine:?}");
    }
    let o = shade(&[file, "--param", "n=1.5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("int"), "{}", stderr(&o));
    let o = shade(&[file, "--param", "a=1,2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("3 comma-separated"), "{}", stderr(&o));
}

#[test]
fn jit_unsupported_builtin_suggests_interp() {
    // `concat` builds a string at run time, which the JIT rejects; if it
    // gains it, point this test at another builtin the JIT lacks.
    let dir = TempDir::new("unsupported");
    let file = dir.write(
        "concat.osl",
        "volume uses_concat(string s = \"abc\", output float len = 0)\n{\n    len = strlen(concat(s, \"de\"));\n}\n",
    );
    let file = file.to_str().unwrap();
    let o = shade(&[file, "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("concat") && e.contains("--interp"), "{e}");
    assert!(stdout(&o).is_empty());
    let lines = json_lines(&shade(&[file, "--json", "--interp"]));
    assert_eq!(f(&lines[0]["outputs"]["len"]), 5.0);
}

#[test]
fn syntax_error_exits_1_with_located_message() {
    let dir = TempDir::new("syntax");
    let file = dir.write("broken.osl", "volume broken(output float o = 0)\n{\n    o = 1 +;\n}\n");
    let o = shade(&[file.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("broken.osl:3:"), "{e}");
    assert!(stdout(&o).is_empty());
}

#[test]
fn table_is_aligned_and_lists_every_column() {
    let dir = TempDir::new("table");
    let file = dir.write("linear.osl", LINEAR);
    let o = shade(&[file.to_str().unwrap(), "--at", "1,2,3", "--at", "10,20,30"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = stdout(&o);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3, "{text}");
    for col in ["P", "o", "c", "sigma_a", "sigma_s", "lobes", "emission"] {
        assert!(lines[0].split_whitespace().any(|w| w == col), "{col} missing: {}", lines[0]);
    }
    // The `o` column starts at the same place in every row.
    let at = lines[0].find("  o ").unwrap() + 2;
    assert!(lines[1][at..].starts_with("3 "), "{text}");
    assert!(lines[2][at..].starts_with("21 "), "{text}");
}

#[test]
fn grid_writes_exr_channels() {
    use exr::prelude::*;
    let dir = TempDir::new("grid");
    let file = dir.write("linear.osl", LINEAR);
    let out = dir.0.join("out.exr");
    let o = shade(&[
        file.to_str().unwrap(),
        "--grid",
        "4",
        "2",
        "--plane",
        "xz",
        "--origin",
        "1,5,0",
        "--size",
        "2",
        "--json",
        "-o",
        out.to_str().unwrap(),
    ]);
    let lines = json_lines(&o);
    assert_eq!(lines.len(), 8);
    // Pixel (i, j) sits at the centre of its cell; rows go down the z axis.
    let second = &lines[1];
    assert_eq!(second["pixel"], serde_json::json!([1, 0]));
    assert_eq!(triple(&second["P"]), [1.0 + 0.75, 5.0, 1.5]);

    let image = read_all_flat_layers_from_file(&out).unwrap();
    let layer = &image.layer_data[0];
    assert_eq!(layer.size, Vec2(4, 2));
    let channel = |name: &str| -> Vec<f32> {
        let c = layer
            .channel_data
            .list
            .iter()
            .find(|c| c.name == *name)
            .unwrap_or_else(|| panic!("no channel {name}"));
        c.sample_data.values_as_f32().collect()
    };
    let o_chan = channel("o");
    for (k, line) in lines.iter().enumerate() {
        let p = triple(&line["P"]);
        assert_eq!(o_chan[k], p[0] * 2.0 + 1.0, "pixel {k}");
    }
    // c = (P[1], time, p) = (5, 0, 1) everywhere; emission equals c.
    assert!(channel("c.R").iter().all(|&v| v == 5.0));
    assert!(channel("Ci.emission.B").iter().all(|&v| v == 1.0));
    assert!(channel("Ci.sigma_a.G").iter().all(|&v| v == 0.0));
    // The temporary file was renamed away.
    let leftovers: Vec<_> =
        std::fs::read_dir(&dir.0).unwrap().filter_map(|e| e.ok()).map(|e| e.file_name()).collect();
    assert_eq!(leftovers.len(), 2, "{leftovers:?}");
}

#[test]
fn output_without_grid_is_refused() {
    let dir = TempDir::new("nogrid");
    let file = dir.write("linear.osl", LINEAR);
    let out = dir.0.join("x.exr");
    let o = shade(&[file.to_str().unwrap(), "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!out.exists());
}

#[test]
fn budget_stop_is_reported_on_stderr() {
    let dir = TempDir::new("budget");
    let file = dir.write(
        "spin.osl",
        "volume spin(output float o = 0)\n{\n    while (1) {\n        o += 1;\n    }\n}\n",
    );
    let o = shade(&[file.to_str().unwrap(), "--json", "--at", "0,0,0", "--at", "1,0,0"]);
    let lines = json_lines(&o);
    assert_eq!(lines.len(), 2);
    let e = stderr(&o);
    assert!(e.contains("2 evaluations stopped by the loop budget"), "{e}");
    // The shader stopped with its output as it stood: positive, finite.
    assert!(f(&lines[0]["outputs"]["o"]) > 0.0);
}

// --- shader groups -------------------------------------------------------

fn library_group(name: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders/groups").join(name).to_str().unwrap().to_string()
}

fn check(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_nimbus")).arg("check").args(args).output().expect("run nimbus")
}

/// A constant 2x2x2 float32 raw volume over [-1, 1]^3 (trilinear sampling
/// of a constant is exact).
fn constant_raw(dir: &TempDir, stem: &str, value: f32) -> String {
    let bytes: Vec<u8> = (0..8).flat_map(|_| value.to_le_bytes()).collect();
    std::fs::write(dir.0.join(format!("{stem}.raw")), bytes).unwrap();
    dir.write(
        &format!("{stem}.json"),
        r#"{"dims": [2, 2, 2], "dtype": "float32", "world_bounds_min": [-1, -1, -1], "world_bounds_max": [1, 1, 1]}"#,
    );
    dir.0.join(format!("{stem}.raw")).to_str().unwrap().to_string()
}

#[test]
fn groups_evaluate_like_shaders_jit_equals_interp() {
    for g in ["fog_fbm.group", "smoke.group", "fire.group"] {
        let file = library_group(g);
        let args = ["--at", "0.3,0.2,0.1", "--at", "-0.7,0.4,0.9", "--json"];
        let jit = json_lines(&shade(&[&[file.as_str()][..], &args[..]].concat()));
        let interp = json_lines(&shade(&[&[file.as_str(), "--interp"][..], &args[..]].concat()));
        assert_eq!(jit, interp, "{g}: JIT and interpreter differ");
        assert_eq!(jit.len(), 2);
        assert!(jit[0]["outputs"].get("sigma_t_out").is_some(), "{g}: the root's outputs: {}", jit[0]);
    }
}

#[test]
fn group_params_name_the_layer() {
    let file = library_group("fog_fbm.group");
    let base = json_lines(&shade(&[&file, "--at", "0.3,0.2,0.1", "--json"]));
    assert!(triple(&base[0]["Ci"]["sigma_s"])[0] > 0.0, "{}", base[0]);
    let dark = json_lines(&shade(&[
        &file,
        "--at",
        "0.3,0.2,0.1",
        "--json",
        "--param",
        "root.scattering_color=0,0,0",
    ]));
    assert_eq!(triple(&dark[0]["Ci"]["sigma_s"]), [0.0; 3]);
    assert_eq!(triple(&dark[0]["Ci"]["sigma_a"]), triple(&base[0]["Ci"]["sigma_a"]), "absorption unchanged");
    let o = shade(&[&file, "--param", "scattering_color=0,0,0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("LAYER.PARAM"), "{}", stderr(&o));
    let o = shade(&[&file, "--param", "root.no_such=1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("has no parameter `no_such`"), "{}", stderr(&o));
}

#[test]
fn fields_bind_by_name_from_a_volume_file() {
    let dir = TempDir::new("group-field");
    let heat = constant_raw(&dir, "heat", 0.5);
    let file = library_group("fire.group");
    for engine in [&[][..], &["--interp"][..]] {
        let at = ["--at", "0.25,-0.5,0.125", "--json"];
        let field_arg = format!("heat={heat}");
        let bound =
            json_lines(&shade(&[&[file.as_str(), "--field", &field_arg][..], &at[..], engine].concat()));
        let valued = json_lines(&shade(
            &[&[file.as_str(), "--param", "flame.heat=0.5"][..], &at[..], engine].concat(),
        ));
        let cold = json_lines(&shade(&[&[file.as_str()][..], &at[..], engine].concat()));
        assert_eq!(bound[0]["Ci"], valued[0]["Ci"], "the field's 0.5 acts as heat = 0.5");
        assert_ne!(bound[0]["Ci"]["emission"], cold[0]["Ci"]["emission"], "heat 0 emits differently");
    }
    // An unused field is reported and not loaded; a missing file is an error.
    let o = shade(&[&file, "--field", &format!("temperature={heat}:heat")]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("no parameter of the group reads it"), "{}", stderr(&o));
    let o = shade(&[&file, "--field", "heat=/no/such/file.vdb"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(stderr(&o).contains("/no/such/file.vdb"), "{}", stderr(&o));
}

#[test]
fn check_links_groups_and_locates_errors() {
    let o = check(&[
        &library_group("fog_fbm.group"),
        &library_group("fire.group"),
        &library_group("smoke.group"),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let dir = TempDir::new("group-check");
    let bad = dir.write(
        "bad.group",
        "shader fbm_fog n ;\nshader root_volume root ;\nconnect n.density root.emission ;\n",
    );
    let o = check(&[bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(e.contains("cannot connect `float n.density` to `color root.emission`"), "{e}");
    assert!(e.contains("bad.group:3:1"), "{e}");
    // A layer from a path next to the group file.
    dir.write("twice.osl", "shader twice(float x = 1.0, output float y = 0.0) { y = 2 * x; }");
    let ok = dir.write(
        "ok.group",
        "param float x 4 ; shader twice.osl t ;\nshader root_volume root ;\nconnect t.y root.density ;\n",
    );
    let o = check(&[ok.to_str().unwrap(), "--dump-ir"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stdout(&o).contains("t.x"), "the dump names layer locals: {}", stdout(&o));
}
