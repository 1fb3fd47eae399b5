//! The generated example fields (`examples/data/{fire,smoke,explosion,
//! ash_cloud}.f3d` and the raw `density_dense_sphere.{raw,json}`, written
//! by `nimbus-dev make-example-fields`):
//!
//! - the binary regenerates them byte for byte (so the committed files are
//!   reproducible and the generator cannot rot unnoticed), within the size
//!   budget;
//! - reading the committed files back gives the generated values at every
//!   voxel, bit for bit, with the generated layout and mapping;
//! - the fields have the structure the example scenes rely on (flame below
//!   smoke, fuel at the burner, the explosion's hot core inside a cooler
//!   shell, a wide flat ash plume, density wherever there is heat; the
//!   dense heap of `dense_sphere.toml` with its light just outside it).
//!
//! The test calls the generator (`nimbus_dev::example_fields`) as well, so
//! it compares against the in-memory fields without a copy of the shapes.

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::DVec3;
use nimbus_runtime::field::{Field, FieldKind, Precision};

use nimbus_dev::example_fields::{ExampleFile, generate, generate_raw};

const FILES: [&str; 4] = ["fire.f3d", "smoke.f3d", "explosion.f3d", "ash_cloud.f3d"];
const RAW_FILES: [&str; 2] = ["density_dense_sphere.raw", "density_dense_sphere.json"];

fn data_dir() -> PathBuf {
    // This crate sits in `dev/` of the repository.
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples/data")
}

fn layer<'a>(ex: &'a ExampleFile, attribute: &str) -> &'a Field {
    ex.fields.iter().find(|f| f.attribute == attribute).unwrap_or_else(|| panic!("{} {attribute}", ex.file))
}

/// Every voxel of `f`: (world position of its centre, value).
fn voxels(f: &Field) -> Vec<(DVec3, f64)> {
    let dw = f.data_window();
    let m = f.mapping_at(0.0);
    let mut out = Vec::new();
    for k in dw.min[2]..=dw.max[2] {
        for j in dw.min[1]..=dw.max[1] {
            for i in dw.min[0]..=dw.max[0] {
                let p = m.voxel_to_world(DVec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5));
                out.push((p, f.voxel_f64([i, j, k], 0)));
            }
        }
    }
    out
}

/// The value-weighted mean of `g` over the voxels of `f`.
fn weighted_mean(f: &Field, g: impl Fn(DVec3) -> f64) -> f64 {
    let (mut s, mut w) = (0.0, 0.0);
    for (p, v) in voxels(f) {
        s += v * g(p);
        w += v;
    }
    assert!(w > 0.0, "{}: empty", f.attribute);
    s / w
}

/// World bounds of the voxels of `f` above `threshold`.
fn support(f: &Field, threshold: f64) -> (DVec3, DVec3) {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for (p, v) in voxels(f) {
        if v > threshold {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    (lo, hi)
}

#[test]
fn the_binary_regenerates_the_committed_files_byte_for_byte() {
    let dir = std::env::temp_dir().join(format!("nimbus-example-fields-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = Command::new(env!("CARGO_BIN_EXE_nimbus-dev"))
        .args(["make-example-fields", dir.to_str().unwrap()])
        .output()
        .expect("run nimbus-dev");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "stderr:\n{}", String::from_utf8_lossy(&out.stderr));
    let mut total = 0;
    for name in FILES.into_iter().chain(RAW_FILES) {
        let fresh = std::fs::read(dir.join(name)).unwrap();
        let committed = std::fs::read(data_dir().join(name)).unwrap();
        assert!(
            fresh == committed,
            "{name}: the regenerated file ({} bytes) differs from examples/data/{name} ({} bytes); \
             if the change is intended, run `nimbus-dev make-example-fields` and commit the result",
            fresh.len(),
            committed.len()
        );
        assert!(committed.len() <= 1 << 20, "{name}: {} bytes", committed.len());
        assert!(stdout.contains(&format!("{name}: {} bytes", committed.len())), "{stdout}");
        total += committed.len();
    }
    assert!(total <= 3 << 20, "{total} bytes");
    // No temporary files left behind.
    let mut names: Vec<String> =
        std::fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name().into_string().unwrap()).collect();
    names.sort();
    let mut want: Vec<String> = FILES.iter().chain(&RAW_FILES).map(|s| s.to_string()).collect();
    want.sort();
    assert_eq!(names, want);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_committed_files_read_back_as_the_generated_fields() {
    let generated = generate().unwrap();
    assert_eq!(generated.iter().map(|e| e.file).collect::<Vec<_>>(), FILES);
    for ex in &generated {
        let file = nimbus_runtime::io::open(data_dir().join(ex.file)).unwrap();
        assert_eq!(file.fields().len(), ex.fields.len(), "{}", ex.file);
        for g in &ex.fields {
            let r = file.load(&format!("{}:{}", g.name, g.attribute)).unwrap();
            let what = format!("{} {}", ex.file, g.attribute);
            assert_eq!(r.kind(), FieldKind::Sparse, "{what}");
            assert_eq!(r.precision(), Precision::F16, "{what}");
            assert_eq!(r.data_window(), g.data_window(), "{what}");
            assert_eq!(r.extents(), g.extents(), "{what}");
            assert_eq!(r.mapping, g.mapping, "{what}");
            assert_eq!(r.metadata, g.metadata, "{what}");
            assert_eq!(r.active_voxels(), g.active_voxels(), "{what}");
            // Sparse: the empty space around the shapes is not stored.
            assert!(g.active_voxels() < g.data_window().voxel_count().unwrap(), "{what}");
            let (rv, gv) = (voxels(&r), voxels(g));
            for ((p, a), (_, b)) in rv.iter().zip(&gv) {
                assert!(a.to_bits() == b.to_bits(), "{what} at {p}: read {a}, generated {b}");
                assert!(a.is_finite() && *a >= 0.0, "{what} at {p}: {a}");
            }
            assert!(gv.iter().any(|(_, v)| *v > 0.5), "{what}: no value above 0.5");
        }
    }
}

#[test]
fn the_fields_have_the_structure_the_examples_rely_on() {
    let generated = generate().unwrap();
    let ex = |name: &str| generated.iter().find(|e| e.file == name).unwrap();

    // Heat and fuel are normalized, and density covers them: the renderer
    // walks the density field's blocks, so emission elsewhere would be lost.
    for name in ["fire.f3d", "explosion.f3d"] {
        let e = ex(name);
        let d = voxels(layer(e, "density"));
        for attribute in ["heat", "fuel"] {
            for ((p, h), (_, dv)) in voxels(layer(e, attribute)).iter().zip(&d) {
                assert!((0.0..=1.0).contains(h), "{name} {attribute} at {p}: {h}");
                assert!(*h == 0.0 || *dv > 0.0, "{name} {attribute} {h} at {p} without density");
            }
        }
    }

    // Fire: the flame at the base, fuel at the burner, smoke above.
    let fire = ex("fire.f3d");
    let heat_y = weighted_mean(layer(fire, "heat"), |p| p.y);
    let fuel_y = weighted_mean(layer(fire, "fuel"), |p| p.y);
    let smoke_y = weighted_mean(layer(fire, "density"), |p| p.y);
    assert!(fuel_y < heat_y && heat_y < 0.5 && smoke_y > 2.0 * heat_y, "{fuel_y} {heat_y} {smoke_y}");
    let (_, heat_hi) = support(layer(fire, "heat"), 0.05);
    let (_, smoke_hi) = support(layer(fire, "density"), 0.05);
    assert!(heat_hi.y < 1.3 && smoke_hi.y > 1.5, "{heat_hi} {smoke_hi}");

    // Smoke: rises and leans downwind (+x).
    let smoke = layer(ex("smoke.f3d"), "density");
    let low_x = weighted_mean(smoke, |p| if p.y < 0.6 { p.x } else { 0.0 })
        / weighted_mean(smoke, |p| if p.y < 0.6 { 1.0 } else { 0.0 });
    let high_x = weighted_mean(smoke, |p| if p.y > 1.2 { p.x } else { 0.0 })
        / weighted_mean(smoke, |p| if p.y > 1.2 { 1.0 } else { 0.0 });
    assert!(high_x > low_x + 0.1, "{low_x} {high_x}");

    // Explosion: heat concentrated in the core, and all three regimes of
    // the explosion shader (smoke below heat 0.15, soot, fire above 0.5)
    // hold a real share of the smoke.
    let e = ex("explosion.f3d");
    let centre = DVec3::new(0.0, 1.12, 0.0);
    let heat_r = weighted_mean(layer(e, "heat"), |p| (p - centre).length());
    let dens_r = weighted_mean(layer(e, "density"), |p| (p - centre).length());
    assert!(heat_r < 0.8 * dens_r, "{heat_r} {dens_r}");
    let heat = voxels(layer(e, "heat"));
    let mut share = [0.0; 3];
    for ((_, d), (_, h)) in voxels(layer(e, "density")).iter().zip(&heat) {
        share[usize::from(*h >= 0.15) + usize::from(*h >= 0.5)] += d;
    }
    let total: f64 = share.iter().sum();
    assert!(share.iter().all(|s| *s > 0.05 * total), "{share:?}");
    assert!(voxels(layer(e, "fuel")).iter().any(|(_, f)| *f > 0.5));

    // Ash cloud: a wide, flat plume (the mass spreads far more across than
    // up), most of it aloft in the drifting layer rather than the column.
    let ash = layer(ex("ash_cloud.f3d"), "density");
    let mean =
        DVec3::new(weighted_mean(ash, |p| p.x), weighted_mean(ash, |p| p.y), weighted_mean(ash, |p| p.z));
    let spread = DVec3::new(
        weighted_mean(ash, |p| (p.x - mean.x).powi(2)),
        weighted_mean(ash, |p| (p.y - mean.y).powi(2)),
        weighted_mean(ash, |p| (p.z - mean.z).powi(2)),
    )
    .map(f64::sqrt);
    assert!(spread.x > 2.5 * spread.y && spread.z > 1.5 * spread.y && mean.y > 1.8, "{mean} {spread}");

    // dense_sphere: a dense core (sigma_t = 30 density up to about 28,
    // optical depths to 12 front to back and 25 end to end), zero on the
    // outer voxel layer,
    // the haze of 0.02 around the light, whose centre (the scene's) is
    // 0.30 from the nearest voxel of density >= 0.5.
    let raws = generate_raw();
    let ex = &raws[0];
    let scene = std::fs::read_to_string(data_dir().join("../dense_sphere.toml")).unwrap();
    assert!(scene.contains("center = [0.58, 0.55, 0.0]"), "the light moved: update this test");
    let light = DVec3::new(0.58, 0.55, 0.0);
    let [nx, ny, nz] = ex.res.map(|r| r as usize);
    let at = |x: usize, y: usize, z: usize| ex.values[(z * ny + y) * nx + x] as f64;
    let centre = |x: usize, y: usize, z: usize| {
        DVec3::from_array(
            [(x, 0), (y, 1), (z, 2)]
                .map(|(k, a)| ex.min[a] + (k as f64 + 0.5) * (ex.max[a] - ex.min[a]) / ex.res[a] as f64),
        )
    };
    let (mut max, mut nearest, mut edge_max) = (0.0f64, f64::INFINITY, 0.0f64);
    for z in 0..nz {
        for y in 0..ny {
            for x in 0..nx {
                let v = at(x, y, z);
                max = max.max(v);
                if v >= 0.5 {
                    nearest = nearest.min((centre(x, y, z) - light).length());
                }
                if x == 0 || y == 0 || z == 0 || x == nx - 1 || y == ny - 1 || z == nz - 1 {
                    edge_max = edge_max.max(v);
                }
            }
        }
    }
    assert!((0.85..=1.0).contains(&max), "{max}");
    assert!((0.28..0.32).contains(&nearest), "{nearest}");
    assert_eq!(edge_max, 0.0);
    let voxel = |a: usize| (ex.max[a] - ex.min[a]) / ex.res[a] as f64;
    let (lx, ly, lz) = [0, 1, 2].map(|a| ((light[a] - ex.min[a]) / voxel(a)) as usize).into();
    assert!((at(lx, ly, lz) - 0.02).abs() < 1e-6, "{}", at(lx, ly, lz));
    // The largest optical depths front to back (z, the camera's axis) and
    // end to end (x).
    let tau_z = (0..nx * ny)
        .map(|r| (0..nz).map(|z| at(r % nx, r / nx, z)).sum::<f64>() * voxel(2) * 30.0)
        .fold(0.0, f64::max);
    let tau_x = (0..ny * nz)
        .map(|r| (0..nx).map(|x| at(x, r % ny, r / ny)).sum::<f64>() * voxel(0) * 30.0)
        .fold(0.0, f64::max);
    assert!((10.0..16.0).contains(&tau_z) && (20.0..30.0).contains(&tau_x), "{tau_z} {tau_x}");
}

/// The raw volume reads back as a dense f16 field holding the generated
/// values (rounded to f16) at the generated voxel centres: non-cubic
/// voxels, cell-centred in the world box of the generator.
#[test]
fn the_raw_volume_reads_back_as_generated() {
    let raws = generate_raw();
    assert_eq!(raws.len(), 1);
    let ex = &raws[0];
    let file = nimbus_runtime::io::open(data_dir().join(format!("{}.raw", ex.stem))).unwrap();
    assert_eq!(file.fields().len(), 1);
    let f = file.load("density").unwrap();
    assert_eq!((f.kind(), f.precision()), (FieldKind::Dense, Precision::F16));
    let [nx, ny, nz] = ex.res.map(|r| r as usize);
    let mut n = 0;
    for (i, (p, v)) in voxels(&f).into_iter().enumerate() {
        let (x, y, z) = (i % nx, (i / nx) % ny, i / (nx * ny));
        let want = [(x, 0), (y, 1), (z, 2)]
            .map(|(k, a)| ex.min[a] + (k as f64 + 0.5) * (ex.max[a] - ex.min[a]) / ex.res[a] as f64);
        assert!((p - DVec3::from_array(want)).abs().max_element() < 1e-9, "voxel {i}: {p} vs {want:?}");
        let g = half::f16::from_f32(ex.values[i]).to_f64();
        assert!(v.to_bits() == g.to_bits(), "voxel {i}: read {v}, generated {g}");
        n += 1;
    }
    assert_eq!(n, nx * ny * nz);
}
