//! `[[volumes]]` with `shader`: scene keys and their located errors.

use std::path::Path;

use nimbus_runtime::media::Medium;
use nimbus_runtime::scene::{Overrides, SceneError, parse};

const HEAD: &str = "[camera]\nposition = [0, 0, 3]\nlook_at = [0, 0, 0]\n\n";

fn scene(dir: &Path, volumes: &str) -> Result<nimbus_runtime::scene::Scene, SceneError> {
    parse(&dir.join("s.toml"), &format!("{HEAD}{volumes}"), &Overrides::default())
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("nimbus_shaded_scene_{}_{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_library_shader_over_a_box_builds_a_shaded_volume() {
    let dir = tmp("ok");
    let s = scene(
        &dir,
        "[[volumes]]\nshader = \"root_volume\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n\
         params = { density = 2.0, scattering_color = [0.5, 0.6, 0.7], ms_octaves = 2 }\nmajorant_scale = 1.5\n",
    )
    .unwrap();
    let Medium::Shaded(v) = &s.media[0] else { panic!("{:?}", s.media[0]) };
    assert_eq!(v.ms().octaves, 2);
    let mut c = nimbus_runtime::media::MediumCoefficients::default();
    v.add_coefficients(glam::Vec3::ZERO, glam::Vec3::NEG_Z, 0.0, &mut c);
    let want = glam::Vec3::new(1.0, 1.2, 1.4);
    assert!((c.sigma_s() - want).abs().max_element() < 1e-6, "{c:?}");
}

#[test]
fn errors_name_the_line_and_the_key() {
    let dir = tmp("errors");
    std::fs::write(dir.join("broken.osl"), "volume broken() {\n  Ci = absorption() * undefined_name;\n}\n")
        .unwrap();
    let cases: [(&str, usize, &str, &str); 6] = [
        (
            "[[volumes]]\nshader = \"root_volume\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\nparams = { nope = 1.0 }\n",
            9,
            "params",
            "no parameter `nope`",
        ),
        (
            "[[volumes]]\nshader = \"no_such_shader\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n",
            6,
            "shader",
            "no library shader",
        ),
        (
            "[[volumes]]\nshader = \"missing.osl\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n",
            6,
            "shader",
            "file not found",
        ),
        (
            "[[volumes]]\nshader = \"broken.osl\"\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n",
            6,
            "shader",
            "undefined_name",
        ),
        ("[[volumes]]\nshader = \"root_volume\"\n", 6, "shader", "needs a region"),
        ("[[volumes]]\ngroup = \"a.group\"\n", 6, "group", "not supported yet"),
    ];
    for (text, line, key, msg) in cases {
        let e = scene(&dir, text).map(|_| ()).unwrap_err();
        assert_eq!(e.key.as_deref(), Some(key), "{e}");
        assert!(e.message.contains(msg), "{e}");
        assert_eq!(e.line, Some(line), "{e}");
    }
    let e = scene(
        &dir,
        "[[volumes]]\nshader = \"root_volume\"\nsigma_a = 1.0\nmin = [-1, -1, -1]\nmax = [1, 1, 1]\n",
    )
    .map(|_| ())
    .unwrap_err();
    assert_eq!(e.key.as_deref(), Some("sigma_a"), "{e}");
}
