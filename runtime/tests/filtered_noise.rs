//! "A filtered noise built with `filterwidth` is smoother at a distance
//! than the unfiltered one, measured" (issue 17): the library's
//! `filtered_fbm` (`shaders/lib/filtered_fbm.osl`, band-limited by
//! `filterwidth(P)`) against the same pattern with filtering off
//! (`filter_scale = 0`, fbm_fog's pattern), shaded through the JIT at the
//! points a camera's pixel rays reach at a distance, with the globals'
//! ray differentials from the runtime's own footprint
//! (`volume::ray::footprint`).
//!
//! Measured per image of 48 x 48 pixels, one sample at each pixel centre:
//! - aliasing error: the RMS difference from a supersampled reference
//!   (the unfiltered pattern box-filtered over the pixel, 8 x 8 samples),
//!   i.e. what the pixel should show;
//! - roughness: the mean squared difference between horizontally
//!   neighbouring pixels.
//!
//! The fog: 8 octaves, gain 0.6, frequency 1; the camera: 40 degrees
//! over 48 pixels (a pixel spans 0.0152 radians). Figures of record
//! (printed by the test, also in the README), unfiltered -> filtered:
//! - distance 12 (footprint 0.18 noise units): aliasing error 0.0117 ->
//!   0.0080 (-32%), roughness 0.00183 -> 0.00112 (-39%);
//! - distance 24 (footprint 0.36): aliasing error 0.0192 -> 0.0144
//!   (-25%), roughness 0.00426 -> 0.00221 (-48%);
//! - distance 3 and 6: -23% / -31% error, -31% / -35% roughness.
//!
//! Near (distance 0.8) the two agree closely (asserted below 0.01 RMS).

use glam::Vec3;
use nimbus_jit::{CompiledShader, Jit, JitOptions, ShaderGlobals};
use nimbus_lang::ir::Literal;
use nimbus_runtime::camera::{Camera, CameraSample};
use nimbus_runtime::media::volume::compile::compile_library;
use nimbus_runtime::media::volume::ray::{RayContext, footprint};

const N: u32 = 48;

struct Setup {
    shader: CompiledShader,
    camera: Camera,
    filter_arg: usize,
    /// The instance values: a rough fog (8 octaves, gain 0.6).
    params: Vec<Option<Literal>>,
}

fn setup() -> Setup {
    let m = compile_library("filtered_fbm").expect("filtered_fbm compiles");
    let f = &m.functions[m.shader.unwrap()];
    let filter_arg = f.arguments.iter().position(|a| a.name == "filter_scale").unwrap();
    let mut params = vec![None; f.arguments.len()];
    for (name, v) in [("octaves", Literal::Int(8)), ("gain", Literal::Float(0.6))] {
        params[f.arguments.iter().position(|a| a.name == name).unwrap()] = Some(v);
    }
    let shader = Jit::compile(&m, &JitOptions::default()).expect("JIT");
    let camera = Camera::new(Vec3::ZERO, Vec3::NEG_Z, Vec3::Y, 40.0, N, N, 0.0, 1.0, [0.0, 0.0]).unwrap();
    Setup { shader, camera, filter_arg, params }
}

impl Setup {
    /// The density at distance `dist` along the ray through raster point
    /// `raster`, filtered or not.
    fn density(&self, raster: [f32; 2], dist: f32, filtered: bool) -> f32 {
        let ray = self.camera.generate_ray(&CameraSample { raster, lens: [0.5; 2], time: 0.0 });
        let (right, up, spread) = self.camera.pixel_frame();
        let ctx = RayContext::camera(ray.o, spread, right, up);
        let p = ray.o + ray.d * dist;
        let [dx, dy, dz] = footprint(&ctx, p, ray.d);
        let g = ShaderGlobals {
            P: p.to_array(),
            I: ray.d.to_array(),
            dPdx: dx.to_array(),
            dPdy: dy.to_array(),
            dPdz: dz.to_array(),
            raytype: ctx.kind,
            ..ShaderGlobals::default()
        };
        let mut params = self.params.clone();
        if !filtered {
            params[self.filter_arg] = Some(Literal::Float(0.0));
        }
        let r = self.shader.run(&g, &params, 1_000_000).unwrap();
        match r.outputs.iter().find(|(n, _)| n == "density") {
            Some((_, Literal::Float(d))) => *d,
            other => panic!("{other:?}"),
        }
    }

    /// (aliasing error, roughness) of one sample per pixel centre, and the
    /// same for the other setting, at `dist`: [(unfiltered), (filtered)].
    fn measure(&self, dist: f32) -> [(f64, f64); 2] {
        let mut reference = vec![0.0f64; (N * N) as usize];
        for y in 0..N {
            for x in 0..N {
                let mut s = 0.0;
                for j in 0..8 {
                    for i in 0..8 {
                        let r = [x as f32 + (i as f32 + 0.5) / 8.0, y as f32 + (j as f32 + 0.5) / 8.0];
                        s += self.density(r, dist, false) as f64;
                    }
                }
                reference[(y * N + x) as usize] = s / 64.0;
            }
        }
        [false, true].map(|filtered| {
            let img: Vec<f64> = (0..N * N)
                .map(|k| self.density([(k % N) as f32 + 0.5, (k / N) as f32 + 0.5], dist, filtered) as f64)
                .collect();
            let err = (img.iter().zip(&reference).map(|(a, b)| (a - b).powi(2)).sum::<f64>()
                / img.len() as f64)
                .sqrt();
            let mut rough = 0.0;
            let mut n = 0;
            for y in 0..N {
                for x in 0..N - 1 {
                    let (a, b) = (img[(y * N + x) as usize], img[(y * N + x + 1) as usize]);
                    rough += (a - b).powi(2);
                    n += 1;
                }
            }
            (err, rough / n as f64)
        })
    }
}

#[test]
fn filtered_fbm_is_smoother_at_a_distance_and_closer_to_the_supersampled_pattern() {
    let s = setup();
    for d in [12.0, 24.0] {
        let [(err_u, rough_u), (err_f, rough_f)] = s.measure(d);
        println!(
            "distance {d}: aliasing error unfiltered {err_u:.4}, filtered {err_f:.4}; \
             roughness unfiltered {rough_u:.5}, filtered {rough_f:.5}"
        );
        assert!(err_f < 0.8 * err_u, "aliasing error at {d}: filtered {err_f} vs unfiltered {err_u}");
        assert!(rough_f < 0.7 * rough_u, "roughness at {d}: filtered {rough_f} vs unfiltered {rough_u}");
    }
    // Up close the footprint resolves the octaves: the filter changes
    // (almost) nothing.
    let mut diff = 0.0f64;
    for k in 0..N * N {
        let r = [(k % N) as f32 + 0.5, (k / N) as f32 + 0.5];
        diff += ((s.density(r, 0.8, true) - s.density(r, 0.8, false)) as f64).powi(2);
    }
    let diff = (diff / (N * N) as f64).sqrt();
    println!("near: filtered vs unfiltered RMS {diff:.4}");
    assert!(diff < 0.01, "{diff}");
}

#[test]
fn without_differentials_filtered_fbm_is_fbm_fog() {
    let s = setup();
    let fog = compile_library("fbm_fog").unwrap();
    let fog = Jit::compile(&fog, &JitOptions::default()).unwrap();
    let nf = fog.layout().args.len();
    for k in 0..64 {
        let p = [k as f32 * 0.37 - 5.0, (k % 7) as f32 * 0.9, (k % 5) as f32 * -1.3];
        let g = ShaderGlobals { P: p, ..ShaderGlobals::default() };
        let a = s.shader.run(&g, &vec![None; s.params.len()], 1_000_000).unwrap();
        let b = fog.run(&g, &vec![None; nf], 1_000_000).unwrap();
        let d = |r: &nimbus_jit::RunResult| r.outputs.iter().find(|(n, _)| n == "density").unwrap().1.clone();
        assert_eq!(d(&a), d(&b), "at {p:?}");
    }
}

/// What derivatives cost (a measurement, printed, not asserted; run with
/// `--ignored`): JIT compile time, optimized IR size and evaluation time
/// of `fbm_fog` against `filtered_fbm` (same fog), the latter without
/// differentials (every octave evaluated, plus the derivative arithmetic)
/// and at distance 12 (octaves dropped).
#[test]
#[ignore]
fn cost_of_derivatives() {
    use std::time::Instant;
    let s = setup();
    let mut fog = compile_library("fbm_fog").unwrap();
    let mut filt = compile_library("filtered_fbm").unwrap();
    let exprs =
        |m: &nimbus_lang::ir::Module| m.functions.iter().map(|(_, f)| f.expressions.len()).sum::<usize>();
    let (fog_checked, filt_checked) = (exprs(&fog), exprs(&filt));
    nimbus_lang::opt::optimize(&mut fog);
    nimbus_lang::opt::optimize(&mut filt);
    println!(
        "IR expressions as checked / optimized: fbm_fog {fog_checked} / {}, filtered_fbm {filt_checked} / {}",
        exprs(&fog),
        exprs(&filt)
    );
    let best_compile = |m: &nimbus_lang::ir::Module| {
        (0..5)
            .map(|_| {
                let t = Instant::now();
                let _ = Jit::compile(m, &JitOptions::default()).unwrap();
                t.elapsed().as_secs_f64() * 1e3
            })
            .fold(f64::INFINITY, f64::min)
    };
    println!("JIT compile ms: fbm_fog {:.2}, filtered_fbm {:.2}", best_compile(&fog), best_compile(&filt));
    let fog_c = Jit::compile(&fog, &JitOptions::default()).unwrap();
    let filt_c = Jit::compile(&filt, &JitOptions::default()).unwrap();
    let time = |c: &CompiledShader, params: &[Option<Literal>], dist: Option<f32>| {
        let mut gs = Vec::new();
        for k in 0..2000u32 {
            let raster = [(k % N) as f32 + 0.5, ((k / N) % N) as f32 + 0.5];
            let ray = s.camera.generate_ray(&CameraSample { raster, lens: [0.5; 2], time: 0.0 });
            let (right, up, spread) = s.camera.pixel_frame();
            let p = ray.o + ray.d * dist.unwrap_or(12.0);
            let mut g = ShaderGlobals { P: p.to_array(), ..ShaderGlobals::default() };
            if dist.is_some() {
                let [dx, dy, dz] = footprint(&RayContext::camera(ray.o, spread, right, up), p, ray.d);
                (g.dPdx, g.dPdy, g.dPdz) = (dx.to_array(), dy.to_array(), dz.to_array());
            }
            gs.push(g);
        }
        (0..5)
            .map(|_| {
                let t = Instant::now();
                for g in &gs {
                    std::hint::black_box(c.run(g, params, 1_000_000).unwrap());
                }
                t.elapsed().as_secs_f64() * 1e9 / gs.len() as f64
            })
            .fold(f64::INFINITY, f64::min)
    };
    let mut fog_params = vec![None; fog_c.layout().args.len()];
    for (i, a) in fog_c.layout().args.iter().enumerate() {
        if a.name == "octaves" {
            fog_params[i] = Some(Literal::Int(8));
        } else if a.name == "gain" {
            fog_params[i] = Some(Literal::Float(0.6));
        }
    }
    println!(
        "ns per evaluation (CompiledShader::run): fbm_fog {:.0}, filtered_fbm without differentials {:.0}, at distance 12 {:.0}",
        time(&fog_c, &fog_params, None),
        time(&filt_c, &s.params, None),
        time(&filt_c, &s.params, Some(12.0))
    );
}
