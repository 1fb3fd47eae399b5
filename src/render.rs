//! Rendering a scene as `nimbus render` does: the overrides, loading (a
//! scene file, or TOML text such as the Python package's scene dicts),
//! rebuilding some of its volumes ([`with_media`]), rendering with
//! progress and cancellation or pass by pass, the outputs, and the
//! summary's figures; and [`Flags`], the per-frame `nimbus render` flags
//! that the Python farm accepts too.
//!
//! `preview` is the quick look: the `preview` quality preset unless a
//! quality is given, the longer image side scaled down to
//! [`PREVIEW_MAX_SIDE`], every bound field at the coarse level whose voxels
//! are about a pixel (`field::coarse`), and outputs renamed
//! `NAME.preview.EXT` so the full render's files are never overwritten.
//! Explicit options (quality, spp, resolution, field level, output) win.
//!
//! Invariants: the same [`Options`] and scene give the same [`Scene`]
//! whichever caller loads it, and rendering goes through
//! `nimbus_runtime::render` only, so the CLI's EXR and the Python
//! package's arrays hold the same film bit for bit.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use nimbus_runtime::build::{Overrides, Scene};
use nimbus_runtime::field::coarse;
use nimbus_runtime::film::Film;
use nimbus_runtime::io::coarse::LevelChoice;
use nimbus_runtime::media::Medium;
pub use nimbus_runtime::render::{Observer, Silent, TileProgress};
use nimbus_runtime::render::{OnPass, RenderStats, StopReason, render_with};
use nimbus_runtime::scene_file::SceneError;
use nimbus_runtime::settings::quality::Quality;
use nimbus_runtime::settings::{Crop, RenderSettings};
use nimbus_runtime::shapes::Shape;
use serde::Serialize;

/// `preview`'s longest image side.
pub const PREVIEW_MAX_SIDE: u32 = 160;

/// Largest samples per pixel an override may ask for: the sampler's
/// sequence length.
pub use nimbus_runtime::sampler::MAX_SPP;
use nimbus_runtime::settings::{MAX_IMAGE_PIXELS, MAX_IMAGE_SIDE};

/// What the command line (or a Python call) sets on top of the scene:
/// the loader's [`Overrides`], and `preview` and `field_level`, which
/// [`Options::overrides`] turns into the overrides' field levels, size
/// cap and preset.
#[derive(Clone, Debug, Default)]
pub struct Options {
    /// Everything but the preview's choices (`field_level` and `max_side`
    /// here are replaced by [`Options::overrides`]).
    pub overrides: Overrides,
    pub preview: bool,
    pub field_level: Option<u32>,
}

impl Options {
    /// The scene loader's overrides.
    pub fn overrides(&self) -> Overrides {
        let mut ov = Overrides {
            field_level: match (self.field_level, self.preview) {
                (Some(k), _) => Some(LevelChoice::Fixed(k)),
                (None, true) => Some(LevelChoice::Auto),
                (None, false) => None,
            },
            max_side: self.preview.then_some(PREVIEW_MAX_SIDE),
            ..self.overrides.clone()
        };
        if self.preview && ov.quality.is_none() {
            ov.quality = Some(Quality::Preview);
        }
        ov
    }
}

/// The `nimbus render` options that apply to each frame's render, as the
/// command line reads them: `nimbus render` flattens them into its own
/// arguments, and the Python farm (`python -m nimbus.farm render`) parses
/// its pass-through words with them, so both take the same flags with the
/// same meanings and the same errors.
#[derive(clap::Args, Clone, Debug, Default)]
pub struct Flags {
    /// Samples per pixel (1..=65536).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_SPP)))]
    pub spp: Option<u32>,
    /// Image size, WxH (e.g. 640x360).
    #[arg(long, value_parser = parse_res)]
    pub res: Option<(u32, u32)>,
    /// Random seed.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Render threads (0 = all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output file: `.png` replaces the PNG output, anything else the EXR.
    #[arg(short = 'o', long = "output")]
    pub output: Option<PathBuf>,
    /// Override any scene key: `--set render.spp=64`,
    /// `--set lights.0.intensity=[1,2,3]`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Quality preset: preview, draft, production or reference (explicit
    /// options such as --spp override it).
    #[arg(long, value_parser = parse_quality)]
    pub quality: Option<Quality>,
    /// Adaptive sampling: stop each pixel when its estimated relative error
    /// falls below this (e.g. 0.02 = 2%).
    #[arg(long, value_parser = parse_positive)]
    pub target_error: Option<f32>,
    /// Adaptive sampling: samples every pixel takes first.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_SPP)))]
    pub min_spp: Option<u32>,
    /// Cap on samples per pixel for adaptive and time-limited renders
    /// (adaptive default: --spp).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_SPP)))]
    pub max_spp: Option<u32>,
    /// Render whole progressive passes for this many seconds and keep the
    /// last complete one (the first pass always completes).
    #[arg(long, value_name = "SECONDS", value_parser = parse_positive)]
    pub time_limit: Option<f32>,
    /// Quick look: preview preset, longer side at most 160, coarse fields,
    /// output NAME.preview.exr/png (explicit options still win).
    #[arg(long)]
    pub preview: bool,
    /// Load every field at this coarse level (voxels 2^K times as large;
    /// default: as stored, or with --preview about a pixel per voxel).
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(0..=coarse::MAX_LEVEL as i64))]
    pub field_level: Option<u32>,
    /// Render only this window, X0,Y0,X1,Y1 in pixels (half-open): its
    /// pixels are exactly the whole render's, written as an EXR data
    /// window inside the whole image (`nimbus merge` assembles crops).
    #[arg(long, value_name = "X0,Y0,X1,Y1", value_parser = Crop::parse)]
    pub crop: Option<Crop>,
    /// Denoise the beauty with Intel Open Image Denoise (as `[output]
    /// denoise = true`); the undenoised beauty stays in the EXR as the
    /// `noisy` layer.
    #[arg(long)]
    pub denoise: bool,
}

impl Flags {
    /// The render options these flags give for `frame` (`None`: the
    /// scene's own frame).
    pub fn options(&self, frame: Option<i64>) -> Options {
        let overrides = Overrides {
            spp: self.spp,
            resolution: self.res,
            seed: self.seed,
            threads: self.threads,
            output: self.output.clone(),
            set: self.set.clone(),
            quality: self.quality,
            target_error: self.target_error,
            min_spp: self.min_spp,
            max_spp: self.max_spp,
            time_limit: self.time_limit,
            frame,
            crop: self.crop,
            denoise: self.denoise,
            ..Default::default()
        };
        Options { overrides, preview: self.preview, field_level: self.field_level }
    }
}

/// `--quality`: a preset's name.
pub fn parse_quality(s: &str) -> Result<Quality, String> {
    Quality::parse(s).ok_or_else(|| format!("unknown quality `{s}` (expected {})", Quality::names()))
}

/// `--target-error`, `--time-limit`: a positive, finite number.
pub fn parse_positive(s: &str) -> Result<f32, String> {
    match s.trim().parse::<f32>() {
        Ok(v) if v > 0.0 && v.is_finite() => Ok(v),
        _ => Err(format!("expected a positive number, got `{s}`")),
    }
}

/// `--res WxH`, checked by [`check_resolution`].
pub fn parse_res(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s.split_once(['x', 'X']).ok_or("expected WxH, e.g. 640x360")?;
    let w: u32 = w.trim().parse().map_err(|_| format!("bad width `{w}`"))?;
    let h: u32 = h.trim().parse().map_err(|_| format!("bad height `{h}`"))?;
    check_resolution(w, h)?;
    Ok((w, h))
}

/// An image size is 1x1 to 65536x65536 and at most 2^28 pixels.
pub fn check_resolution(w: u32, h: u32) -> Result<(), String> {
    let side = MAX_IMAGE_SIDE;
    if w == 0 || h == 0 || w > side || h > side || (w as u64) * (h as u64) > MAX_IMAGE_PIXELS {
        return Err(format!(
            "image size must be between 1x1 and {side}x{side} (at most 2^28 pixels), got {w}x{h}"
        ));
    }
    Ok(())
}

/// Where a scene comes from.
#[derive(Copy, Clone, Debug)]
pub enum SceneSource<'a> {
    File(&'a Path),
    /// TOML text read as if from the file `name` (paths resolve next to
    /// it; a bare name resolves them in the working directory).
    Text {
        name: &'a Path,
        text: &'a str,
    },
}

/// `dir/name.ext` -> `dir/name.preview.ext`.
pub fn preview_name(p: &Path) -> PathBuf {
    let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = match p.extension() {
        Some(e) => format!("{stem}.preview.{}", e.to_string_lossy()),
        None => format!("{stem}.preview"),
    };
    p.with_file_name(name)
}

/// Loads and builds the scene with `opts` applied (preview renames
/// included).
pub fn load(src: SceneSource, opts: &Options) -> Result<Scene, SceneError> {
    let ov = opts.overrides();
    let mut scene = match src {
        SceneSource::File(p) if nimbus_usd::is_stage(p) => {
            let stage = translate_stage(p, &ov)?;
            nimbus_runtime::build::parse(p, &stage.text, &ov).map_err(|e| stage.explain(e))?
        }
        SceneSource::File(p) => nimbus_runtime::build::load(p, &ov)?,
        SceneSource::Text { name, text } => nimbus_runtime::build::parse(name, text, &ov)?,
    };
    if opts.preview {
        // Rename the outputs the explicit output did not name (it replaces
        // one of them).
        let explicit_png = opts
            .overrides
            .output
            .as_ref()
            .map(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png")));
        let st = &mut scene.settings;
        if explicit_png != Some(false) {
            st.exr = st.exr.as_deref().map(preview_name);
        }
        if explicit_png != Some(true) {
            st.png = st.png.as_deref().map(preview_name);
        }
    }
    Ok(scene)
}

/// A USD stage as a scene document at the overrides' frame (see
/// `nimbus_usd`), its warnings (what the stage holds that Nimbus does not
/// render) printed to stderr, once per load.
pub fn translate_stage(path: &Path, ov: &Overrides) -> Result<nimbus_usd::Translation, SceneError> {
    let stage =
        nimbus_usd::translate(path, nimbus_usd::Request { frame: ov.frame, resolution: ov.resolution })?;
    for w in &stage.warnings {
        eprintln!("nimbus: warning: {}: {w}", path.display());
    }
    Ok(stage)
}

/// The fraction of a render done at `tp`, for progress reports: tiles of
/// the one round of a plain render; for an adaptive render, rounds out of
/// the most it can take (samples double per round from `min_spp` to
/// `max_spp`); for a time-limited one, the time used of the limit. It
/// never reaches 1 before the render returns.
pub fn fraction_done(st: &RenderSettings, tp: TileProgress, elapsed: Duration) -> f64 {
    let round = tp.done as f64 / tp.tiles.max(1) as f64;
    let sp = &st.sampling;
    let f = match (sp.target_error, sp.time_limit) {
        (Some(_), _) => {
            let max = sp.max_spp.unwrap_or(st.spp).max(1);
            let min = sp.min_spp.clamp(1, max);
            let rounds = (max as f64 / min as f64).log2().ceil() + 1.0;
            (tp.rounds_done as f64 + round) / rounds
        }
        (None, Some(t)) => elapsed.as_secs_f64() / t.max(1e-3) as f64,
        (None, None) => round,
    };
    f.clamp(0.0, 0.999)
}

/// The scene `prev` with `media` in place of its media, the rest kept
/// (lights, BVH, light selection and octave tables derived again): the
/// partial rebuild of `nimbus serve`, which builds only the volumes an
/// edit touched (each through [`load`]) and puts them back in their slots.
pub fn with_media(prev: &Scene, media: Vec<Medium>) -> Scene {
    let surfaces: Vec<(Shape, _)> = prev
        .shapes
        .iter()
        .zip(&prev.prims)
        .filter(|(_, p)| p.light.is_none())
        .map(|(s, p)| (s.clone(), p.material))
        .collect();
    Scene::new(prev.settings.clone(), prev.camera.clone(), surfaces, prev.lights.clone(), media)
}

/// Renders `scene` quietly as progressive passes (its settings say how
/// many), calling `on_pass` with the film and its samples per pixel after
/// every complete pass: `nimbus serve` shows each.
pub fn render_passes<'a>(
    scene: &'a Scene,
    cancel: &AtomicBool,
    on_pass: &'a mut OnPass<'a>,
) -> Result<(Film, RenderStats), String> {
    render_with(scene, &Silent, cancel, Some(on_pass))
}

/// Renders `scene` ([`nimbus_runtime::render`]), reporting its progress
/// to `observer` from the render threads; setting `cancel` stops it (what
/// is done is kept, see [`StopReason`]).
pub fn render(
    scene: &Scene,
    observer: &dyn Observer,
    cancel: &AtomicBool,
) -> Result<(Film, RenderStats), String> {
    nimbus_runtime::render::render(scene, observer, cancel)
}

/// The PNG `nimbus render` writes for `film` (the sRGB quick look), as
/// bytes: what the Python package's `Image._repr_png_` shows.
pub fn png_bytes(film: &Film) -> Result<Vec<u8>, String> {
    nimbus_runtime::output::encode_png(film, png::Compression::Balanced)
}

/// The same pixels as [`png_bytes`], encoded for speed over size:
/// `nimbus serve` sends one after every pass.
pub fn png_bytes_fast(film: &Film) -> Result<Vec<u8>, String> {
    nimbus_runtime::output::encode_png(film, png::Compression::Fast)
}

/// Writes the scene's outputs (the EXR, then the PNG); one result per
/// output the scene names. `summary` is the render's
/// [`nimbus_runtime::output::merge::summary_attr`]: its deterministic figures ride in the EXR's
/// header, so that `nimbus merge` can add up the crops'.
pub fn write_outputs(st: &RenderSettings, film: &Film, summary: &str) -> Vec<(PathBuf, Result<(), String>)> {
    use nimbus_runtime::output as out_;
    let mut out = Vec::new();
    let denoised = if st.denoise && (st.exr.is_some() || st.png.is_some()) {
        match denoise(film) {
            Ok(d) => Some(d),
            Err(e) => {
                // Nothing is written undenoised under a name that was
                // asked to hold a denoised image.
                for p in st.exr.iter().chain(&st.png) {
                    out.push((p.clone(), Err(e.clone())));
                }
                return out;
            }
        }
    } else {
        None
    };
    if let Some(p) = &st.exr {
        let r = match &denoised {
            Some(d) => out_::write_exr_of(p, film, st.half, summary, out_::denoise::channels(film, d)),
            None => out_::write_exr_with(p, film, st.half, summary),
        };
        out.push((p.clone(), r));
    }
    if let Some(p) = &st.png {
        let r = match &denoised {
            Some(d) => out_::write_png_rgb(p, film.width, film.height, d),
            None => out_::write_png(p, film),
        };
        out.push((p.clone(), r));
    }
    out
}

/// OIDN, installed into Nimbus's cache on first use when it is nowhere to
/// be found (and `NIMBUS_OIDN` does not name a place), so that `--denoise`
/// works on a fresh machine.
pub fn oidn() -> Result<nimbus_runtime::output::denoise::Oidn, String> {
    use nimbus_runtime::output::denoise::{Oidn, PYOIDN, install};
    match Oidn::load() {
        Ok(o) => Ok(o),
        Err(e) if std::env::var_os("NIMBUS_OIDN").is_some() => Err(e),
        Err(_) => {
            eprintln!(
                "nimbus: denoising: installing Intel Open Image Denoise ({PYOIDN} from PyPI, about 90 MB)"
            );
            let dir = install()?;
            eprintln!("nimbus: denoising: installed into {}", dir.display());
            Oidn::load()
        }
    }
}

/// The film's beauty denoised by OIDN ([`nimbus_runtime::output::denoise`]),
/// on [`nimbus_runtime::output::denoise::THREADS`] threads whatever the
/// render's: OIDN's result depends on its thread count.
pub fn denoise(film: &Film) -> Result<Vec<[f32; 3]>, String> {
    let (w, h) = (film.width as usize, film.height as usize);
    oidn()?.denoise(&film.beauty_rgb(), None, w, h, nimbus_runtime::output::denoise::THREADS)
}

/// The level and size of every bound field, e.g. `density level 1
/// (32x32x32)`.
pub fn field_levels(media: &[Medium]) -> Vec<String> {
    let mut out = Vec::new();
    for m in media {
        if let Medium::Shaded(v) = m {
            for b in v.bound_fields() {
                let n = b.field.data_window().size().unwrap_or([0; 3]);
                out.push(format!(
                    "{} level {} ({}x{}x{})",
                    b.param,
                    coarse::level_of(&b.field),
                    n[0],
                    n[1],
                    n[2]
                ));
            }
        }
    }
    out
}

/// The figures of the end-of-render summary
/// ([`nimbus_runtime::render::summary`]), as numbers.
#[derive(Clone, Debug, Serialize)]
pub struct Figures {
    /// Seconds per phase (`load+build`, `render`, ...).
    pub times: Vec<(String, f64)>,
    pub threads: usize,
    pub tiles_done: usize,
    pub tiles_total: usize,
    pub interrupted: bool,
    /// `done`, `converged`, `time_limit` or `interrupted`.
    pub stop: &'static str,
    pub samples: u64,
    pub samples_per_second: f64,
    pub spp_min: u32,
    pub spp_max: u32,
    pub spp_mean: f64,
    pub passes: u32,
    pub decision_samples: u64,
    pub converged_pixels: u64,
    pub pixels: u64,
    /// Estimated relative RMSE (`None` below 2 samples per pixel).
    pub rel_rmse: Option<f64>,
    pub camera_rays: u64,
    pub indirect_rays: u64,
    pub shadow_rays: u64,
    pub medium_evals: u64,
    pub real_collisions: u64,
    pub null_collisions: u64,
    pub shader_evals: u64,
    pub extinction_evals: u64,
    pub guarded: u64,
    pub nonfinite_results: u64,
    pub budget_stops: u64,
    pub index_clamps: u64,
    pub nan_samples: u64,
    pub majorant_violations: u64,
    pub peak_memory_bytes: Option<u64>,
    /// The summary as `nimbus render` prints it.
    pub text: String,
}

/// The summary's figures for `stats` and the timed `phases`.
pub fn figures(stats: &RenderStats, phases: &[(&str, Duration)]) -> Figures {
    let c = &stats.counters;
    let sh = &stats.shaders;
    Figures {
        times: phases.iter().map(|(n, d)| (n.to_string(), d.as_secs_f64())).collect(),
        threads: stats.threads,
        tiles_done: stats.tiles_done,
        tiles_total: stats.tiles_total,
        interrupted: stats.interrupted,
        stop: match stats.stop {
            StopReason::Done => "done",
            StopReason::Converged => "converged",
            StopReason::TimeLimit => "time_limit",
            StopReason::Interrupted => "interrupted",
        },
        samples: stats.samples,
        samples_per_second: stats.samples as f64 / stats.render_time.as_secs_f64().max(1e-9),
        spp_min: stats.spp_min,
        spp_max: stats.spp_max,
        spp_mean: stats.samples as f64 / stats.pixels.max(1) as f64,
        passes: stats.passes,
        decision_samples: stats.decision_samples,
        converged_pixels: stats.converged_pixels,
        pixels: stats.pixels,
        rel_rmse: stats.rel_rmse,
        camera_rays: c.camera_rays,
        indirect_rays: c.indirect_rays,
        shadow_rays: c.shadow_rays,
        medium_evals: c.medium_evals,
        real_collisions: c.real_collisions,
        null_collisions: c.null_collisions,
        shader_evals: sh.evals,
        extinction_evals: sh.extinction_evals,
        guarded: sh.guarded,
        nonfinite_results: sh.nonfinite_results,
        budget_stops: sh.budget_stops,
        index_clamps: sh.index_clamps,
        nan_samples: stats.nan_samples,
        majorant_violations: c.majorant_violations,
        peak_memory_bytes: nimbus_runtime::render::peak_memory_bytes(),
        text: nimbus_runtime::render::summary(stats, phases),
    }
}
