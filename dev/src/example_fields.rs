//! `nimbus-dev make-example-fields [DIR]`: writes the small simulation-like
//! fields the example scenes read (`examples/data/*.f3d`): a fire plume,
//! a smoke column, an explosion and an ash cloud; and the dense cumulus
//! heap of `examples/dense_sphere.toml` as a raw volume
//! (`density_dense_sphere.raw` + `.json`), the format the Mitsuba side by
//! side (`scripts/peers/dense_sphere.py`) reads without a Field3D reader.
//!
//! Each field is a closed-form shape (a plume, puffs, a fireball) whose
//! surface and interior are broken up by the shader library's own Perlin
//! noise (`nimbus_lang::library::noise`, OSL's noise bit for bit): domain
//! warping for turbulent edges and billow noise (sums of `|noise|`) for
//! cauliflower puffs, so the fields read as simulations rather than
//! spheres. They are stored as sparse half-precision Field3D layers (8^3
//! blocks, only blocks with a non-zero voxel allocated) with a matrix
//! mapping that puts the voxels in world units (cubic voxels, the ground at
//! y = 0).
//!
//! | file | layers | voxels | world box |
//! |---|---|---|---|
//! | fire.f3d | density, heat, fuel | 56 x 88 x 48 | x -0.6..0.8, y 0..2.2, z -0.6..0.6 |
//! | smoke.f3d | density | 48 x 64 x 48 | x -0.6..0.9, y 0..2, z -0.75..0.75 |
//! | explosion.f3d | density, heat, fuel | 64 x 64 x 64 | x, z -1..1, y 0..2 |
//! | ash_cloud.f3d | density | 64 x 32 x 48 | x -4..4, y 0..4, z -3..3 |
//! | density_dense_sphere.raw | density (dense f16) | 96 x 64 x 48 | x -0.8..0.8, y 0..1, z -0.36..0.36 |
//!
//! The raw volume has non-cubic voxels (1/60 x 1/64 x 1/66.7), cell-centred
//! like every Nimbus field (voxel `i` centred at `min + (i + 0.5) size / n`,
//! as Mitsuba's `gridvolume` is), and is zero on its outer voxel layer, so
//! clamp-to-edge and zero padding mean the same there.
//!
//! Invariants:
//! - **Reproducible to the byte.** The values use only `+ - * /`, `sqrt`,
//!   `abs`, `min`/`max` and the library noise (itself pure arithmetic on
//!   the arguments' bits), never a libm transcendental (`exp`, `powf`,
//!   `sin`), whose last bit may differ between platforms; the Field3D
//!   writer is deterministic. So the same binary writes the same bytes on
//!   any machine, and a test (`dev/tests/example_fields.rs`) regenerates the
//!   files and compares them with the committed ones.
//! - Every value is finite and non-negative; `heat` and `fuel` lie in
//!   [0, 1]; `density` is positive wherever `heat` is (the renderer walks
//!   the density field's blocks, so emission outside them would be lost).
//! - Files are written atomically (a temporary file, then a rename), so an
//!   error never leaves a half-written file under the final name.
//!
//! Exit codes: 0 written; 1 a field or file could not be written.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use glam::DVec3;
use nimbus::volume::write_atomic;
use nimbus_lang::library::noise::{perlin3, vperlin3};
use nimbus_runtime::field::{Box3i, Field, FieldData, Mapping, MetaValue, Metadata, Precision, SparseField};
use nimbus_runtime::io::{f3d, raw};

/// The `generator` the files record. It keeps the command's name from when
/// it shipped in `nimbus` (`nimbus make-example-fields`): it is part of the
/// committed files' bytes, which the generator reproduces exactly.
const GENERATOR: &str = "nimbus make-example-fields";

#[derive(clap::Args)]
pub struct Args {
    /// The folder to write the .f3d files to (created if missing).
    #[arg(default_value = "examples/data")]
    dir: PathBuf,
}

/// One example volume: its file name and its fields (one partition, one
/// layer per field).
pub struct ExampleFile {
    pub file: &'static str,
    pub fields: Vec<Field>,
}

/// Block order of the sparse fields: 8^3 blocks, small enough that the
/// empty space around a plume costs nothing in the file.
const BLOCK_ORDER: u32 = 3;

/// How one example is sampled: `eval` gives the layers' values at a world
/// point (voxel centres of `res` cubic voxels of side `voxel` from `min`).
struct Spec {
    file: &'static str,
    name: &'static str,
    layers: &'static [&'static str],
    res: [u32; 3],
    min: [f64; 3],
    voxel: f64,
    eval: fn([f32; 3]) -> [f32; 3],
}

const SPECS: [Spec; 4] = [
    Spec {
        file: "fire.f3d",
        name: "fire",
        layers: &["density", "heat", "fuel"],
        res: [56, 88, 48],
        min: [-0.6, 0.0, -0.6],
        voxel: 0.025,
        eval: fire,
    },
    Spec {
        file: "smoke.f3d",
        name: "smoke",
        layers: &["density"],
        res: [48, 64, 48],
        min: [-0.6, 0.0, -0.75],
        voxel: 1.0 / 32.0,
        eval: smoke,
    },
    Spec {
        file: "explosion.f3d",
        name: "explosion",
        layers: &["density", "heat", "fuel"],
        res: [64, 64, 64],
        min: [-1.0, 0.0, -1.0],
        voxel: 1.0 / 32.0,
        eval: explosion,
    },
    Spec {
        file: "ash_cloud.f3d",
        name: "ash_cloud",
        layers: &["density"],
        res: [64, 32, 48],
        min: [-4.0, 0.0, -3.0],
        voxel: 0.125,
        eval: ash_cloud,
    },
];

/// Every example's fields, in the order of the table in the module docs.
pub fn generate() -> Result<Vec<ExampleFile>, String> {
    SPECS.iter().map(build).collect()
}

/// A dense example volume written as a raw file: `res` voxels filling the
/// world box `min..max` (voxels need not be cubic), values x fastest.
pub struct RawExample {
    /// File stem: `<stem>.raw` and `<stem>.json`. The raw reader takes the
    /// attribute from the stem's first word, so it starts with `density_`.
    pub stem: &'static str,
    pub res: [u32; 3],
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub values: Vec<f32>,
}

/// The raw example volumes (the last row of the module docs' table).
pub fn generate_raw() -> Vec<RawExample> {
    let (res, min, max) = ([96u32, 64, 48], [-0.8f64, 0.0, -0.36], [0.8f64, 1.0, 0.36]);
    let [nx, ny, nz] = res.map(|r| r as usize);
    let mut values = Vec::with_capacity(nx * ny * nz);
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let w = [(i, 0), (j, 1), (k, 2)]
                    .map(|(v, a)| (min[a] + (v as f64 + 0.5) * (max[a] - min[a]) / res[a] as f64) as f32);
                let v = cumulus(w, min, max);
                debug_assert!(v.is_finite() && v >= 0.0, "{v} at {w:?}");
                values.push(v);
            }
        }
    }
    vec![RawExample { stem: "density_dense_sphere", res, min, max, values }]
}

/// The raw example's two files: `(name, bytes)` for the `.raw` then the
/// `.json`.
pub fn encode_raw(ex: &RawExample) -> Result<[(String, Vec<u8>); 2], String> {
    let (data, json) = raw::encode_f16(
        ex.stem,
        ex.res,
        &ex.values,
        DVec3::from_array(ex.min),
        DVec3::from_array(ex.max),
        GENERATOR,
    )
    .map_err(|e| format!("{}: {e}", ex.stem))?;
    Ok([(format!("{}.raw", ex.stem), data), (format!("{}.json", ex.stem), json.into_bytes())])
}

pub fn run(args: Args) -> ExitCode {
    match write_all(&args.dir) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nimbus-dev make-example-fields: {e}");
            ExitCode::FAILURE
        }
    }
}

fn write_all(dir: &Path) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    for ex in generate()? {
        let path = dir.join(ex.file);
        let refs: Vec<&Field> = ex.fields.iter().collect();
        let bytes = f3d::encode(&refs).map_err(|e| format!("{}: {e}", path.display()))?;
        write_atomic(&path, &bytes)?;
        let layers: Vec<String> = ex
            .fields
            .iter()
            .map(|f| {
                let blocks = match f.data() {
                    FieldData::Sparse(s) => format!("{}/{}", s.allocated_blocks(), s.block_count()),
                    _ => "dense".into(),
                };
                format!("{} ({} blocks)", f.attribute, blocks)
            })
            .collect();
        println!("{}: {} bytes; {}", path.display(), bytes.len(), layers.join(", "));
    }
    for ex in generate_raw() {
        for (name, bytes) in encode_raw(&ex)? {
            let path = dir.join(&name);
            write_atomic(&path, &bytes)?;
            println!("{}: {} bytes; density (dense f16)", path.display(), bytes.len());
        }
    }
    Ok(())
}

/// Samples `spec` at every voxel centre and stores each layer as a sparse
/// f16 field, allocating only blocks that hold a non-zero value.
fn build(spec: &Spec) -> Result<ExampleFile, String> {
    let [nx, ny, nz] = spec.res.map(|r| r as usize);
    let err = |e: nimbus_runtime::field::FieldError| format!("{}: {}", spec.file, e.0);
    let mut values = vec![[0.0f32; 3]; nx * ny * nz];
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let p = [i, j, k].map(|v| v as f64 + 0.5);
                let w = [0, 1, 2].map(|a| (spec.min[a] + p[a] * spec.voxel) as f32);
                let v = (spec.eval)(w);
                debug_assert!(v.iter().all(|x| x.is_finite() && *x >= 0.0), "{}: {v:?} at {w:?}", spec.file);
                values[(k * ny + j) * nx + i] = v;
            }
        }
    }
    let window = Box3i::from_res(spec.res);
    let min = DVec3::from_array(spec.min);
    let size = DVec3::new(nx as f64, ny as f64, nz as f64) * spec.voxel;
    let mapping = Mapping::world_box(min, min + size).map_err(err)?;
    let mut meta = Metadata::new();
    meta.insert("generator".into(), MetaValue::Str(GENERATOR.into()));
    let bs = 1usize << BLOCK_ORDER;
    let mut fields = Vec::new();
    for (layer, attribute) in spec.layers.iter().enumerate() {
        let mut s = SparseField::new(window, window, 1, Precision::F16, BLOCK_ORDER).map_err(err)?;
        let br = s.block_res();
        let mut block = vec![0.0f32; bs * bs * bs];
        for bk in 0..br[2] {
            for bj in 0..br[1] {
                for bi in 0..br[0] {
                    let mut any = false;
                    for (n, slot) in block.iter_mut().enumerate() {
                        let (i, j, k) = (n & (bs - 1), (n >> BLOCK_ORDER) & (bs - 1), n >> (2 * BLOCK_ORDER));
                        let v = [bi as usize * bs + i, bj as usize * bs + j, bk as usize * bs + k];
                        // Voxels of a block hanging over the window are stored
                        // but never read; keep them zero.
                        *slot = if v[0] < nx && v[1] < ny && v[2] < nz {
                            values[(v[2] * ny + v[1]) * nx + v[0]][layer]
                        } else {
                            0.0
                        };
                        // Anything that rounds to a non-zero half counts.
                        any |= *slot >= 3.0e-8;
                    }
                    if any {
                        s.set_block([bi, bj, bk], &block).map_err(err)?;
                    }
                }
            }
        }
        let field = Field::new(spec.name, *attribute, mapping.clone(), FieldData::Sparse(s))
            .with_metadata(meta.clone());
        fields.push(field);
    }
    Ok(ExampleFile { file: spec.file, fields })
}

// ---------------------------------------------------------------------------
// Shapes. Each takes a world point and returns its layers' values; unused
// layers are 0. Noise offsets decorrelate the noises a shape combines.
// ---------------------------------------------------------------------------

type V3 = [f32; 3];

fn add(a: V3, b: V3) -> V3 {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn mul(a: V3, s: f32) -> V3 {
    a.map(|x| x * s)
}

fn length(a: V3) -> f32 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// OSL's `smoothstep`: 0 below `e0`, 1 above `e1`, a cubic in between.
fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Fractal sum of signed Perlin noise, `octaves` octaves of lacunarity 2 and
/// gain 0.5: about [-1, 1], mean 0.
fn fbm(p: V3, octaves: u32) -> f32 {
    let (mut sum, mut amp, mut f) = (0.0, 0.5, 1.0);
    for _ in 0..octaves {
        sum += amp * perlin3(mul(p, f));
        amp *= 0.5;
        f *= 2.0;
    }
    sum
}

/// Billow noise: a fractal sum of `|noise|`, normalized to [0, 1] (mean
/// about 0.25). Its creases make the rounded puffs of smoke.
fn billow(p: V3, octaves: u32) -> f32 {
    let (mut sum, mut norm, mut amp, mut f) = (0.0, 0.0, 0.5, 1.0);
    for _ in 0..octaves {
        sum += amp * perlin3(mul(p, f)).abs();
        norm += amp;
        amp *= 0.5;
        f *= 2.0;
    }
    sum / norm
}

/// `p` displaced by `amount` times vector noise of frequency `freq`.
fn warp(p: V3, freq: f32, amount: f32, offset: V3) -> V3 {
    add(p, mul(vperlin3(add(mul(p, freq), offset)), amount))
}

/// A billowy surface offset for a shape function `s` (> 0 inside): two
/// scales of billow noise, centred on their mean.
fn billows(p: V3, freq: f32, amount: f32) -> f32 {
    amount * (billow(mul(p, freq), 3) - 0.25) + 0.5 * amount * (billow(mul(p, 2.7 * freq), 2) - 0.25)
}

/// `density`, raised where needed so that it is at least `min(heat, 0.05)`
/// and `min(fuel, 0.05)`: positive wherever they are, even after rounding
/// to half (rounding is monotone).
fn cover(density: f32, heat: f32, fuel: f32) -> f32 {
    density.max(heat.max(fuel).min(0.05))
}

/// A rising fire plume: a flame core at the base (heat falling with height,
/// tongues of varying height, fuel at the burner), cooling into a leaning,
/// widening smoke column above.
fn fire(q: V3) -> [f32; 3] {
    let [x, y, z] = q;
    // Turbulence stretched vertically (rising gas), two scales.
    let n = vperlin3([x * 3.0 + 11.3, y * 1.6 - 3.7, z * 3.0 + 7.1]);
    let m = vperlin3([x * 8.0 - 2.9, y * 4.0 + 5.3, z * 8.0 + 1.7]);
    let wx = x + 0.09 * n[0] + 0.03 * m[0];
    let wy = y + 0.06 * n[1];
    let wz = z + 0.09 * n[2] + 0.03 * m[2];

    // Flame: a teardrop whose height varies around the plume (tongues).
    let tongue = 0.8 + 0.3 * perlin3([wx * 4.5 + 3.1, y * 0.9, wz * 4.5 - 8.2]);
    let t = (wy / tongue).clamp(0.0, 1.0);
    let rf = 0.30 * (1.0 - t).sqrt();
    let r = (wx * wx + wz * wz).sqrt();
    let core = if rf > 0.0 { smoothstep(0.0, 0.55, 1.0 - r / rf) } else { 0.0 };
    let flicker = 0.8 + 0.2 * fbm([x * 6.0, y * 3.0 - 1.0, z * 6.0], 3);
    let heat = (core * (1.0 - 0.65 * t) * flicker).clamp(0.0, 1.0);
    let fuel = smoothstep(0.0, 0.5, 1.0 - r / 0.24) * (1.0 - smoothstep(0.0, 0.3, wy));

    // Smoke: leaning downwind (+x), widening with height, billowy, fading
    // out before the top of the box.
    let cx = 0.05 * y * y;
    let rs = 0.10 + 0.12 * y;
    let dx = wx - cx;
    let rsm = (dx * dx + wz * wz).sqrt();
    let s = 1.0 - rsm / rs + billows([x, y - 0.3, z], 3.5, 0.7);
    let body = 0.55 + 0.45 * billow([x * 5.0 + 4.0, y * 3.0, z * 5.0], 3);
    let smoke = smoothstep(0.0, 0.35, s) * smoothstep(0.3, 1.0, y) * (1.0 - smoothstep(1.6, 2.1, y)) * body;
    let fuel = fuel.clamp(0.0, 1.0);
    // A little soot in the flame itself, so the flame lies inside the
    // density field's support.
    [cover(smoke.max(0.25 * core.max(fuel)), heat, fuel), heat, fuel]
}

/// A smoke column from a source on the ground, leaning downwind and
/// breaking into billowing puffs as it rises.
fn smoke(q: V3) -> [f32; 3] {
    let [x, y, z] = q;
    let w = warp(q, 2.2, 0.08, [5.2, -1.3, 2.8]);
    let cx = -0.2 + 0.12 * y * y;
    let rs = 0.07 + 0.17 * y;
    let dx = w[0] - cx;
    let r = (dx * dx + w[2] * w[2]).sqrt();
    let s = 1.0 - r / rs + billows(w, 3.0, 0.9);
    let body = 0.7 + 0.3 * fbm([x * 4.0 - 6.0, y * 4.0, z * 4.0 + 2.0], 3);
    let d = smoothstep(0.0, 0.3, s) * (1.0 - smoothstep(1.55, 1.95, y)) * body;
    [d.max(0.0), 0.0, 0.0]
}

/// An explosion: a billowing fireball on a smoky stem with a dust skirt on
/// the ground. Heat is high in the core and reaches the surface in pockets;
/// fuel burns in blobs inside; the shell is cooler (soot, then smoke).
fn explosion(q: V3) -> [f32; 3] {
    let [x, y, z] = q;
    let w = warp(q, 1.8, 0.12, [-4.1, 2.2, 9.6]);
    // Fireball.
    let c = [0.0, 1.12, 0.0];
    let d_ball = length(add(w, mul(c, -1.0))) / 0.58;
    let s_ball = 1.0 - d_ball + billows(w, 2.4, 1.0);
    // Stem: a rising column under the ball, widening upwards.
    let rstem = 0.10 + 0.12 * y;
    let r = (w[0] * w[0] + w[2] * w[2]).sqrt();
    let s_stem = (1.0 - r / rstem + billows(w, 4.0, 0.8)).min((0.75 - y) * 4.0);
    // Skirt: dust pushed out along the ground.
    let s_skirt = (1.0 - (r / 0.85) - y / 0.18 + billows(w, 5.0, 0.7)).min(1.0);
    let body = 0.6 + 0.4 * fbm([x * 4.0 + 1.0, y * 4.0 - 2.0, z * 4.0 + 3.0], 3);
    let density = (smoothstep(0.0, 0.2, s_ball) * body)
        .max(0.7 * smoothstep(0.0, 0.3, s_stem) * body)
        .max(0.5 * smoothstep(0.0, 0.3, s_skirt) * body);
    let pockets = 0.35 * fbm([x * 3.0 - 7.0, y * 3.0 + 4.0, z * 3.0], 3);
    let heat = (smoothstep(0.05, 0.6, s_ball + pockets).max(0.12 * smoothstep(0.0, 0.3, s_stem)))
        * smoothstep(0.0, 0.05, density);
    let blobs = 0.5 + 0.5 * perlin3([x * 4.0 + 2.5, y * 4.0, z * 4.0 - 1.5]);
    let fuel = smoothstep(0.3, 0.75, s_ball) * smoothstep(0.5, 0.75, blobs);
    let (heat, fuel) = (heat.clamp(0.0, 1.0), fuel.clamp(0.0, 1.0));
    [cover(density, heat, fuel), heat, fuel]
}

/// A volcanic ash cloud: a column from a vent at the upwind end (x = -3)
/// that bends over into a wide, flat, billowing layer drifting downwind,
/// thickening and spreading sideways as it goes, then thinning out.
fn ash_cloud(q: V3) -> [f32; 3] {
    let [x, y, z] = q;
    let w = warp(q, 0.45, 0.3, [1.7, 8.8, -3.3]);
    let along = w[0] + 3.0; // distance downwind of the vent
    // The drifting layer: an ellipse in (y, z) per x.
    let yc = 2.8 - 0.06 * along;
    let th = 0.35 + 0.06 * along;
    let wz = 0.6 + 0.32 * along;
    let ey = (w[1] - yc) / th;
    let ez = w[2] / wz;
    let upwind = smoothstep(-0.7, 0.1, along);
    let s_layer = (1.0 - (ey * ey + ez * ez).sqrt()) * upwind + billows(w, 0.8, 0.9) - (1.0 - upwind);
    // The eruption column, bending downwind near the top.
    let cx = -3.0 + 0.08 * w[1] * w[1];
    let rc = 0.3 + 0.1 * w[1];
    let dx = w[0] - cx;
    let r = (dx * dx + w[2] * w[2]).sqrt();
    let s_col = (1.0 - r / rc + billows(w, 1.2, 0.8)).min((yc + 0.2 - w[1]) * 2.0);
    let fade = 1.0 - smoothstep(2.0, 3.8, x);
    let body = 0.55 + 0.45 * billow([x * 1.3 + 3.0, y * 1.3, z * 1.3 - 5.0], 3);
    let d = smoothstep(0.0, 0.25, s_layer.max(s_col)) * fade * body;
    [d.max(0.0), 0.0, 0.0]
}

/// The dense cumulus heap of `examples/dense_sphere.toml`: five overlapping
/// puffs (centre, radius) with billowy surfaces, a dense core (density up
/// to about 0.92: sigma_t 28 there at the scene's scale of 30, optical
/// depths to 12 front to back and 25 end to end), a thin haze (density 0.02) filling the rest of the box around
/// the sphere light, and everything faded to 0 over the outer 0.02..0.08 of
/// the box `min..max`, so the outer voxel layer is exactly 0.
fn cumulus(q: V3, min: [f64; 3], max: [f64; 3]) -> f32 {
    const PUFFS: [(V3, f32); 5] = [
        ([-0.32, 0.42, 0.0], 0.30),
        ([0.0, 0.36, 0.02], 0.27),
        ([-0.12, 0.64, -0.02], 0.22),
        ([0.17, 0.30, -0.03], 0.19),
        ([-0.56, 0.33, 0.02], 0.19),
    ];
    let [x, y, z] = q;
    let w = warp(q, 2.6, 0.05, [3.1, -7.4, 1.9]);
    let mut s = f32::NEG_INFINITY;
    for (c, r) in PUFFS {
        s = s.max(1.0 - length(add(w, mul(c, -1.0))) / r);
    }
    let s = s + billows(w, 4.0, 0.3);
    let body = 0.75 + 0.25 * billow([x * 6.0 + 2.0, y * 6.0 - 1.0, z * 6.0 + 4.0], 3);
    let core = smoothstep(0.0, 0.3, s) * body;
    let wall = [0, 1, 2]
        .map(|a| ((q[a] as f64 - min[a]).min(max[a] - q[a] as f64)) as f32)
        .into_iter()
        .fold(f32::INFINITY, f32::min);
    core.max(0.02) * smoothstep(0.02, 0.08, wall)
}
