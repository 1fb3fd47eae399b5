//! The solver end to end: determinism (same bits at 1 and 2 threads and
//! across runs, files included), physical behaviour (a warm plume rises,
//! fuel burns into heat and smoke, the flow leaves divergence only where
//! gas expands), and frames the renderer's reader reads back exactly.

use nimbus_runtime::field::{Field, Interp};
use nimbus_runtime::io::f3d;
use nimbus_sim::grid::CellBox;
use nimbus_sim::{Sim, output, presets};

fn run(preset: presets::Preset, res: usize, frames: u32, threads: usize) -> Sim {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let mut sim = Sim::new(preset, Some(res)).unwrap();
        for _ in 0..frames {
            sim.frame();
        }
        sim
    })
}

fn encode(sim: &Sim, frame: i64) -> Vec<u8> {
    let fields = output::frame_fields(sim, frame, output::CUTOFF).unwrap();
    let refs: Vec<&Field> = fields.iter().collect();
    f3d::encode(&refs).unwrap()
}

fn bits(sim: &Sim) -> Vec<u32> {
    let mut v = Vec::new();
    for a in [&sim.density, &sim.temperature, &sim.fuel, &sim.flame] {
        v.extend(a.data.iter().map(|x| x.to_bits()));
    }
    for c in &sim.vel.c {
        v.extend(c.data.iter().map(|x| x.to_bits()));
    }
    v
}

#[test]
fn the_same_bits_at_any_thread_count_and_run() {
    for preset in [presets::fire(), presets::explosion()] {
        let name = preset.name;
        let a = run(preset.clone(), 32, 6, 1);
        let b = run(preset.clone(), 32, 6, 2);
        let c = run(preset, 32, 6, 2);
        assert!(a.density.data.iter().any(|&x| x > 0.0), "{name}: nothing was simulated");
        assert!(bits(&a) == bits(&b), "{name}: 1 and 2 threads differ");
        assert!(bits(&b) == bits(&c), "{name}: two runs differ");
        assert_eq!(encode(&a, 6), encode(&b, 6), "{name}: the files differ");
    }
}

/// Density-weighted mean height of the smoke.
fn smoke_height(sim: &Sim) -> f64 {
    let n = sim.n;
    let (mut m, mut my) = (0.0f64, 0.0f64);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let d = f64::from(sim.density.at(i, j, k));
                m += d;
                my += d * (j as f64 + 0.5) * f64::from(sim.h);
            }
        }
    }
    my / m
}

#[test]
fn a_warm_plume_rises_and_stays_divergence_free() {
    let mut sim = Sim::new(presets::smoke(), Some(32)).unwrap();
    let mut heights = Vec::new();
    for _ in 0..12 {
        let st = sim.frame();
        for s in &st {
            assert!(s.solve.relative_residual <= 1e-4, "{:?}", s.solve);
            assert!(s.solve.iterations <= 20, "{:?}", s.solve);
        }
        heights.push(smoke_height(&sim));
    }
    // The centre of mass climbs every frame (warm smoke is buoyant), by
    // 0.10 m over the last 8 frames (measured 0.101 m at 32 cells, while
    // the vent keeps adding smoke at the floor).
    assert!(heights.windows(2).all(|w| w[1] > w[0]), "{heights:?}");
    assert!(heights[11] > heights[3] + 0.08, "{heights:?}");
    // No combustion: the velocity is divergence-free in the active box.
    let b: CellBox = sim.active;
    let v = &sim.vel;
    let mut worst = 0.0f32;
    let mut scale = 0.0f32;
    for k in b.lo[2]..b.hi[2] {
        for j in b.lo[1]..b.hi[1] {
            for i in b.lo[0]..b.hi[0] {
                let d = v.outflow(i, j, k);
                worst = worst.max(d.abs());
                scale = scale.max(v.c[1].at(i, j, k).abs());
            }
        }
    }
    assert!(worst < 1e-2 * scale, "max |div| {worst} against max |v| {scale}");
}

#[test]
fn fuel_burns_into_heat_smoke_and_flame() {
    let sim = run(presets::fire(), 32, 18, 2);
    let sum = |a: &nimbus_sim::grid::Array3| a.data.iter().map(|&x| f64::from(x)).sum::<f64>();
    let (fuel, heat, smoke) = (sum(&sim.fuel), sum(&sim.temperature), sum(&sim.density));
    assert!(fuel > 0.0 && heat > 0.0 && smoke > 0.0, "fuel {fuel}, heat {heat}, smoke {smoke}");
    // The fire emits no smoke itself: all of it is soot from burned fuel.
    assert!(sim.flame.data.iter().all(|&x| (0.0..=1.0).contains(&x)));
    assert!(sim.flame.data.iter().any(|&x| x > 0.5), "nothing burns hard");
    for a in [&sim.density, &sim.temperature, &sim.fuel] {
        assert!(a.data.iter().all(|x| x.is_finite() && *x >= 0.0));
    }
    // Hot gas rises above the burner: heat above 0.5 m (the burner's top
    // is at 0.37 m).
    let n = sim.n;
    let j0 = (0.5 / sim.h) as usize;
    let high: f64 = (0..n[2])
        .flat_map(|k| (j0..n[1]).flat_map(move |j| (0..n[0]).map(move |i| (i, j, k))))
        .map(|(i, j, k)| f64::from(sim.temperature.at(i, j, k)))
        .sum();
    assert!(high > 0.05 * heat, "heat above 0.5 m: {high} of {heat}");
}

#[test]
fn frames_read_back_as_written() {
    let sim = run(presets::fire(), 32, 8, 2);
    let dir = std::env::temp_dir().join(format!("nimbus_sim_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("fire.0008.f3d");
    std::fs::write(&path, encode(&sim, 8)).unwrap();
    let file = nimbus_runtime::io::open(&path).unwrap();
    let mut names: Vec<String> = file.fields().iter().map(|d| d.attribute.clone()).collect();
    names.sort();
    let mut want = output::FIELDS.map(String::from).to_vec();
    want.sort();
    assert_eq!(names, want);
    let density = file.load("density").unwrap();
    let vel = file.load("vel").unwrap();
    assert_eq!(vel.components(), 3);
    let n = sim.n;
    let mut checked = 0;
    for k in (0..n[2]).step_by(3) {
        for j in (0..n[1]).step_by(3) {
            for i in (0..n[0]).step_by(3) {
                let d = sim.density.at(i, j, k);
                let want = if d >= output::CUTOFF { half::f16::from_f32(d).to_f32() } else { 0.0 };
                assert_eq!(
                    density.voxel_f64([i as i32, j as i32, k as i32], 0) as f32,
                    want,
                    "density at {i} {j} {k}"
                );
                if d > 0.01 {
                    // Half resolution: the voxel holding this cell is the mean
                    // of its 2^3 cells.
                    let (hi, hj, hk) = (i / 2, j / 2, k / 2);
                    let mut want = [0.0f32; 3];
                    for m in 0..8 {
                        let c = sim.vel.at_cell(2 * hi + (m & 1), 2 * hj + ((m >> 1) & 1), 2 * hk + (m >> 2));
                        for a in 0..3 {
                            want[a] += 0.125 * c[a];
                        }
                    }
                    for (c, w) in want.iter().enumerate() {
                        let got = vel.voxel_f64([hi as i32, hj as i32, hk as i32], c) as f32;
                        assert_eq!(got, half::f16::from_f32(*w).to_f32(), "vel.{c} at {hi} {hj} {hk}");
                    }
                    checked += 1;
                }
            }
        }
    }
    assert!(checked > 20, "only {checked} smoky voxels checked");
    // World placement: the cell (i, j, k) centre is origin + (i + 0.5) h.
    let (i, j, k) = (n[0] / 2, 2usize, n[2] / 2);
    let w = sim.world([i as f32 + 0.5, j as f32 + 0.5, k as f32 + 0.5]);
    let s =
        density.sample_world(glam::DVec3::new(w[0] as f64, w[1] as f64, w[2] as f64), 0.0, Interp::Linear);
    let d = density.voxel_f64([i as i32, j as i32, k as i32], 0) as f32;
    assert!((s[0] - d).abs() <= 1e-3 * d.max(1e-3), "{} vs {d}", s[0]);
    std::fs::remove_dir_all(&dir).ok();
}

/// Density-weighted mean x and z of the smoke, relative to the domain's
/// centre, in cells.
fn smoke_centre_xz(sim: &Sim) -> (f64, f64) {
    let n = sim.n;
    let (mut m, mut mx, mut mz) = (0.0f64, 0.0f64, 0.0f64);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let d = f64::from(sim.density.at(i, j, k));
                m += d;
                mx += d * (i as f64 + 0.5 - n[0] as f64 / 2.0);
                mz += d * (k as f64 + 0.5 - n[2] as f64 / 2.0);
            }
        }
    }
    (mx / m, mz / m)
}

#[test]
fn a_symmetric_source_stays_centred() {
    // No noise anywhere: the problem is mirror-symmetric in x and z, so the
    // smoke's centre stays on the axis; a staggering or stencil offset
    // error would push it sideways.
    let mut p = presets::smoke();
    p.emitters[0].noise_amount = 0.0;
    p.turbulence.amplitude = 0.0;
    let mut sim = Sim::new(p, Some(32)).unwrap();
    for _ in 0..24 {
        sim.frame();
    }
    let (x, z) = smoke_centre_xz(&sim);
    assert!(x.abs() < 0.05 && z.abs() < 0.05, "centre off the axis by ({x}, {z}) cells");
}
