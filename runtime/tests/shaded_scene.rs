//! `[[volumes]]` with `shader`: scene keys and their located errors.

use std::path::Path;

use nimbus_runtime::build::{Overrides, parse};
use nimbus_runtime::media::Medium;
use nimbus_runtime::media::volume::ray::RayContext;
use nimbus_runtime::scene_file::SceneError;

const HEAD: &str = "[camera]\nposition = [0, 0, 3]\nlook_at = [0, 0, 0]\n\n";

fn scene(dir: &Path, volumes: &str) -> Result<nimbus_runtime::build::Scene, SceneError> {
    parse(&dir.join("s.toml"), &format!("{HEAD}{volumes}"), &Overrides::default())
}

fn tmp(name: &str) -> std::path::PathBuf {
    nimbus_tests::scratch_dir(&format!("shaded-scene-{name}"))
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
    v.add_coefficients(glam::Vec3::ZERO, glam::Vec3::NEG_Z, 0.0, &RayContext::NONE, &mut c);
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
        ("[[volumes]]\ngroup = \"a.group\"\n", 6, "group", "file not found"),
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

/// A `.group` volume: the density field binds to the root layer by name,
/// `params` set `layer.param` instance values (and the root's MS
/// controls), and the linked group gives the same coefficients as the
/// same shader with the same values as a single-shader volume.
#[test]
fn a_group_volume_equals_the_single_shader_volume() {
    let dir = tmp("group");
    let vdb = nimbus_tests::examples().join("data/cloud64_density.vdb");
    std::fs::copy(&vdb, dir.join("cloud.vdb")).unwrap();
    std::fs::write(
        dir.join("cloud.group"),
        "param float density_scale 20 ;\nparam color scattering_color 0.9 0.9 0.9 ;\nshader root_volume root ;\n",
    )
    .unwrap();
    let g = scene(
        &dir,
        "[[volumes]]\ngroup = \"cloud.group\"\nfile = \"cloud.vdb\"\n\
         params = { \"root.absorption_color\" = [0.1, 0.1, 0.1], \"root.anisotropy\" = 0.5, \"root.ms_octaves\" = 3 }\n",
    )
    .unwrap();
    let s = scene(
        &dir,
        "[[volumes]]\nshader = \"root_volume\"\nfile = \"cloud.vdb\"\n\
         params = { density_scale = 20, scattering_color = 0.9, absorption_color = 0.1, anisotropy = 0.5 }\n",
    )
    .unwrap();
    let (Medium::Shaded(g), Medium::Shaded(s)) = (&g.media[0], &s.media[0]) else { panic!() };
    assert_eq!(g.ms().octaves, 3);
    let names = |v: &nimbus_runtime::media::volume::ShadedVolume| -> Vec<String> {
        v.bound_fields().iter().map(|b| b.param.clone()).collect()
    };
    assert_eq!(names(g), ["density"]);
    assert_eq!(names(g), names(s));
    let mut nonzero = 0;
    for i in 0..400 {
        let t = i as f32 / 400.0;
        let p = glam::Vec3::new(-0.45 + 0.9 * t, 0.3 * (7.0 * t).sin(), 0.2 * (3.0 * t).cos());
        let (mut a, mut b) = Default::default();
        g.add_coefficients(p, glam::Vec3::NEG_Z, 0.0, &RayContext::NONE, &mut a);
        s.add_coefficients(p, glam::Vec3::NEG_Z, 0.0, &RayContext::NONE, &mut b);
        let (a, b): (nimbus_runtime::media::MediumCoefficients, nimbus_runtime::media::MediumCoefficients) =
            (a, b);
        assert!(
            (a.sigma_t() - b.sigma_t()).abs().max_element() <= 1e-6 * b.sigma_t().max_element(),
            "{p}: {a:?} {b:?}"
        );
        assert_eq!(a.lobes[0].phase, b.lobes[0].phase);
        nonzero += (b.sigma_t().max_element() > 0.0) as u32;
    }
    assert!(nonzero > 50, "the probe line misses the cloud ({nonzero} hits)");
    let mut ta = Vec::new();
    let mut tb = Vec::new();
    let ray = nimbus_runtime::geometry::Ray::new(glam::Vec3::new(0.0, 0.0, 2.0), glam::Vec3::NEG_Z, 0.0);
    g.segments(&ray, 0.0, 10.0, &mut ta);
    s.segments(&ray, 0.0, 10.0, &mut tb);
    assert_eq!(ta, tb, "the same majorants");
}
