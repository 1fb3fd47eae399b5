//! `nimbus.render` and `nimbus.Image`.
//!
//! The scene loads and renders through `nimbus::render` exactly as `nimbus
//! render` does, so at the same settings `Image.beauty` holds the EXR's
//! `R G B A` channels bit for bit (f32 EXRs; a `half` EXR holds them
//! rounded to f16).
//!
//! Threads: the render runs on its own thread with the GIL released; the
//! calling thread wakes every [`TICK`] to run Python's signal handlers
//! (Ctrl-C raises `KeyboardInterrupt` there) and the progress callback. An
//! exception from either sets the render's cancel flag, which the renderer
//! checks before each tile and pixel row, and is raised once the tiles in
//! flight finish. Python's own SIGINT handler stays installed (the CLI's
//! `ctrlc` handler is never installed here).

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use nimbus::render::{Options, SceneSource};
use nimbus_runtime::build::Scene;
use nimbus_runtime::film::Film;
use nimbus_runtime::render::{Progress, TileProgress};
use nimbus_runtime::settings::quality::Quality;
use nimbus_runtime::settings::{Crop, RenderSettings};
use pyo3::exceptions::{PyOSError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::convert;
use crate::errors;

/// How often the calling thread checks signals and reports progress.
const TICK: Duration = Duration::from_millis(50);

/// A rendered image: `.beauty` (H, W, 4) float32 RGBA, `.aovs` (name to
/// (H, W, 3) arrays, plus `sample_count` (H, W)), `.summary` (the CLI
/// summary's figures) and `.write(path)`.
#[pyclass(module = "nimbus", frozen)]
pub struct Image {
    film: Film,
    settings: RenderSettings,
    /// The render's summary figures for the EXR header, as the CLI writes
    /// them (`merge::summary_attr`), so `write` gives the CLI's bytes.
    header_summary: String,
    #[pyo3(get)]
    beauty: Py<PyAny>,
    #[pyo3(get)]
    aovs: Py<PyDict>,
    #[pyo3(get)]
    summary: Py<PyDict>,
}

#[pymethods]
impl Image {
    /// Writes the image as the CLI does: with no path, the scene's
    /// `[output]` files (EXR and/or PNG); with a path, a PNG for `.png` and
    /// the EXR otherwise. Returns the paths written.
    #[pyo3(signature = (path=None))]
    fn write(&self, py: Python<'_>, path: Option<PathBuf>) -> PyResult<Vec<String>> {
        if self.settings.exr.is_none() && self.settings.png.is_none() && path.is_none() {
            return Err(PyValueError::new_err(
                "the scene names no output ([output] exr/png); pass a path to write()",
            ));
        }
        let results = py.detach(|| match path {
            Some(p) => {
                let r = nimbus::render::write_image(&p, &self.film, self.settings.half, &self.header_summary);
                vec![(p, r)]
            }
            None => nimbus::render::write_outputs(&self.settings, &self.film, &self.header_summary),
        });
        let mut written = Vec::new();
        for (p, r) in results {
            r.map_err(PyOSError::new_err)?;
            written.push(p.display().to_string());
        }
        Ok(written)
    }

    #[getter]
    fn width(&self) -> u32 {
        self.film.width
    }

    #[getter]
    fn height(&self) -> u32 {
        self.film.height
    }

    fn __repr__(&self) -> String {
        format!("<nimbus.Image {}x{}>", self.film.width, self.film.height)
    }
}

fn quality(q: &str) -> PyResult<Quality> {
    Quality::parse(q).ok_or_else(|| {
        PyValueError::new_err(format!("quality: unknown `{q}` (expected {})", Quality::names()))
    })
}

/// `set` as the CLI's `--set key.path=value` strings (values as TOML).
fn set_strings(set: &Bound<'_, PyDict>) -> PyResult<Vec<String>> {
    let mut out = Vec::new();
    for (k, v) in set.iter() {
        let k: String = k.extract().map_err(|_| PyTypeError::new_err("set: keys must be strings"))?;
        let v = convert::to_toml(&v, &format!("set[{k:?}]"))?;
        out.push(format!("{k}={v}"));
    }
    Ok(out)
}

/// Renders a scene: a path to a scene TOML, or a dict of the same
/// structure (paths in it relative to the working directory).
#[pyfunction]
#[pyo3(signature = (scene, *, spp=None, resolution=None, seed=None, threads=None, quality=None, set=None, progress=None, frame=None, crop=None))]
#[allow(clippy::too_many_arguments)]
pub fn render(
    py: Python<'_>,
    scene: &Bound<'_, PyAny>,
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    seed: Option<u64>,
    threads: Option<usize>,
    quality: Option<&str>,
    set: Option<&Bound<'_, PyDict>>,
    progress: Option<Py<PyAny>>,
    frame: Option<i64>,
    crop: Option<(i64, i64, i64, i64)>,
) -> PyResult<Image> {
    let opts = options(spp, resolution, seed, threads, quality, set, frame, crop)?;
    if let Some(p) = &progress
        && !p.bind(py).is_callable()
    {
        return Err(PyTypeError::new_err("progress: expected a callable taking the fraction done"));
    }
    let t0 = Instant::now();
    let scene = load_scene(py, scene, &opts)?;
    let t_load = t0.elapsed();
    render_loaded(py, scene, progress, t_load)
}

/// The options of a call (the CLI's overrides), checked.
#[allow(clippy::too_many_arguments)]
fn options(
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    seed: Option<u64>,
    threads: Option<usize>,
    quality: Option<&str>,
    set: Option<&Bound<'_, PyDict>>,
    frame: Option<i64>,
    crop: Option<(i64, i64, i64, i64)>,
) -> PyResult<Options> {
    let mut opts = Options::default();
    if let Some(f) = frame {
        if !(-nimbus_runtime::build::MAX_FRAME..=nimbus_runtime::build::MAX_FRAME).contains(&f) {
            return Err(PyValueError::new_err(format!("frame: {f} is out of range")));
        }
        opts.overrides.frame = Some(f);
    }
    if let Some((x0, y0, x1, y1)) = crop {
        let text = format!("{x0},{y0},{x1},{y1}");
        opts.overrides.crop =
            Some(Crop::parse(&text).map_err(|e| PyValueError::new_err(format!("crop: {e}")))?);
    }
    if let Some(s) = spp {
        if !(1..=nimbus::render::MAX_SPP as i64).contains(&s) {
            return Err(PyValueError::new_err(format!(
                "spp: must be 1..={}, got {s}",
                nimbus::render::MAX_SPP
            )));
        }
        opts.overrides.spp = Some(s as u32);
    }
    if let Some((w, h)) = resolution {
        let (w, h) = match (u32::try_from(w), u32::try_from(h)) {
            (Ok(w), Ok(h)) => (w, h),
            _ => return Err(PyValueError::new_err(format!("resolution: got ({w}, {h})"))),
        };
        nimbus::render::check_resolution(w, h)
            .map_err(|e| PyValueError::new_err(format!("resolution: {e}")))?;
        opts.overrides.resolution = Some((w, h));
    }
    opts.overrides.seed = seed;
    opts.overrides.threads = threads;
    opts.overrides.quality = quality.map(self::quality).transpose()?;
    if let Some(s) = set {
        opts.overrides.set = set_strings(s)?;
    }
    Ok(opts)
}

/// Loads a scene (a path, or a dict as TOML text named so that its paths
/// resolve in the working directory) with `opts`, the GIL released.
fn load_scene(py: Python<'_>, scene: &Bound<'_, PyAny>, opts: &Options) -> PyResult<Scene> {
    let from_dict = scene.is_instance_of::<PyDict>();
    let name = PathBuf::from("<scene dict>");
    let (path, text) = if from_dict {
        let doc = convert::to_toml(scene, "scene")?;
        let text = toml::to_string(&doc).map_err(|e| PyValueError::new_err(format!("scene: {e}")))?;
        (None, text)
    } else if scene.is_instance_of::<PyString>() || scene.hasattr("__fspath__")? {
        let p: PathBuf = scene.extract()?;
        if !p.is_file() {
            return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
                "scene file not found: {}",
                p.display()
            )));
        }
        (Some(p), String::new())
    } else {
        return Err(PyTypeError::new_err(format!(
            "scene: expected a path or a dict, got {}",
            scene.get_type().name()?
        )));
    };
    let loaded = py.detach(|| {
        let src = match &path {
            Some(p) => SceneSource::File(p),
            None => SceneSource::Text { name: &name, text: &text },
        };
        nimbus::render::load(src, opts)
    });
    loaded.map_err(|e| errors::scene_error(py, &e, from_dict))
}

/// What the farm needs to cut a scene into tasks: its image size and its
/// outputs, for `frame` and the overrides (the scene is loaded, so a
/// missing frame's file is a `SceneError` here).
#[pyfunction]
#[pyo3(signature = (scene, *, spp=None, resolution=None, seed=None, set=None, frame=None))]
pub fn scene_info<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    seed: Option<u64>,
    set: Option<&Bound<'py, PyDict>>,
    frame: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options(spp, resolution, seed, None, None, set, frame, None)?;
    let scene = load_scene(py, scene, &opts)?;
    let st = &scene.settings;
    let d = PyDict::new(py);
    d.set_item("width", st.width)?;
    d.set_item("height", st.height)?;
    d.set_item("spp", st.spp)?;
    d.set_item("frame", st.frame)?;
    d.set_item("exr", st.exr.as_ref().map(|p| p.display().to_string()))?;
    d.set_item("png", st.png.as_ref().map(|p| p.display().to_string()))?;
    d.set_item("render_id", format!("{:016x}", scene.render_id))?;
    Ok(d)
}

/// Renders a loaded scene on a worker thread while this one handles
/// signals and progress.
fn render_loaded(
    py: Python<'_>,
    scene: Scene,
    progress: Option<Py<PyAny>>,
    t_load: Duration,
) -> PyResult<Image> {
    // Render on a worker; this thread handles signals and progress.
    let cancel = AtomicBool::new(false);
    let fraction = AtomicU64::new(0f64.to_bits());
    let start = Instant::now();
    let observe = |tp: TileProgress| {
        let f = nimbus::render::fraction_done(&scene.settings, tp, start.elapsed());
        fraction.fetch_max(f.to_bits(), Ordering::Relaxed);
    };
    let mut failure: Option<PyErr> = None;
    let mut last = -1.0f64;
    let result = py.detach(|| {
        let caller = std::thread::current();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = nimbus::render::render(&scene, Progress::Quiet, &cancel, Some(&observe));
                caller.unpark();
                r
            });
            while !worker.is_finished() {
                std::thread::park_timeout(TICK);
                if failure.is_some() {
                    continue;
                }
                let f = f64::from_bits(fraction.load(Ordering::Relaxed));
                let r = Python::attach(|py| -> PyResult<()> {
                    py.check_signals()?;
                    if let Some(cb) = &progress
                        && f > last
                    {
                        cb.call1(py, (f,))?;
                    }
                    Ok(())
                });
                last = last.max(f);
                if let Err(e) = r {
                    cancel.store(true, Ordering::Relaxed);
                    failure = Some(e);
                }
            }
            worker.join()
        })
    });
    if let Some(e) = failure {
        return Err(e);
    }
    let (film, stats) = match result {
        Ok(r) => r.map_err(PyValueError::new_err)?,
        Err(_) => return Err(pyo3::exceptions::PyRuntimeError::new_err("the render thread panicked")),
    };
    // A signal that came after the last tick.
    py.check_signals()?;
    if let Some(cb) = &progress {
        cb.call1(py, (1.0f64,))?;
    }

    let figures = nimbus::render::figures(&stats, &[("load+build", t_load), ("render", stats.render_time)]);
    let summary = figures_dict(py, &figures)?;
    let (w, h) = (film.width as usize, film.height as usize);
    let channels = film.channels();
    let get = |name: &str| channels.iter().find(|(n, _)| n == name).map(|(_, v)| v.as_slice());
    let mut rgba = vec![0f32; w * h * 4];
    for (c, n) in ["R", "G", "B", "A"].iter().enumerate() {
        if let Some(v) = get(n) {
            for (i, x) in v.iter().enumerate() {
                rgba[i * 4 + c] = *x;
            }
        }
    }
    let beauty = convert::array(py, rgba, &[h, w, 4])?.unbind();
    let aovs = PyDict::new(py);
    for (name, _) in &channels {
        let Some(base) = name.strip_suffix(".R") else { continue };
        let mut rgb = vec![0f32; w * h * 3];
        for (c, n) in ["R", "G", "B"].iter().enumerate() {
            if let Some(v) = get(&format!("{base}.{n}")) {
                for (i, x) in v.iter().enumerate() {
                    rgb[i * 3 + c] = *x;
                }
            }
        }
        aovs.set_item(base, convert::array(py, rgb, &[h, w, 3])?)?;
    }
    if let Some(v) = get("sample_count") {
        aovs.set_item("sample_count", convert::array(py, v.to_vec(), &[h, w])?)?;
    }
    Ok(Image {
        header_summary: nimbus_runtime::output::merge::summary_attr(&stats),
        settings: scene.settings.clone(),
        film,
        beauty,
        aovs: aovs.unbind(),
        summary: summary.unbind(),
    })
}

/// The summary's figures as a dict (through JSON, so it holds exactly the
/// serialised figures; `times` becomes a dict of phase to seconds).
fn figures_dict<'py>(py: Python<'py>, f: &nimbus::render::Figures) -> PyResult<Bound<'py, PyDict>> {
    let mut v = serde_json::to_value(f).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let times: serde_json::Map<String, serde_json::Value> =
        f.times.iter().map(|(n, s)| (n.clone(), serde_json::json!(s))).collect();
    v["times"] = serde_json::Value::Object(times);
    let text = serde_json::to_string(&v).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(py.import("json")?.call_method1("loads", (text,))?.cast_into::<PyDict>()?)
}

/// Reads every channel of an EXR's first layer: a dict of channel name to
/// an (H, W) float32 array (f16 channels widened exactly), as Nimbus's own
/// tests read images.
#[pyfunction]
pub fn read_exr<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    if !path.is_file() {
        return Err(pyo3::exceptions::PyFileNotFoundError::new_err(format!(
            "EXR file not found: {}",
            path.display()
        )));
    }
    let (w, h, channels) =
        py.detach(|| nimbus_runtime::output::read_exr_channels(&path)).map_err(PyOSError::new_err)?;
    let out = PyDict::new(py);
    for (name, v) in channels {
        out.set_item(name, convert::array(py, v, &[h, w])?)?;
    }
    Ok(out)
}

/// Assembles crops of one render into the whole image at `output`
/// (`nimbus merge`): bit-identical to rendering it whole; overlaps, gaps
/// and crops of other renders raise `ValueError` and write nothing.
#[pyfunction]
pub fn merge<'py>(py: Python<'py>, inputs: Vec<PathBuf>, output: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let r = py
        .detach(|| nimbus_runtime::output::merge::merge(&inputs, &output))
        .map_err(PyValueError::new_err)?;
    let d = PyDict::new(py);
    d.set_item("width", r.width)?;
    d.set_item("height", r.height)?;
    d.set_item("crops", r.crops)?;
    d.set_item("summary", r.summary)?;
    Ok(d)
}

/// The frames of `A-B[xSTEP]` (`nimbus render --frames`).
#[pyfunction]
pub fn parse_frames(frames: &str) -> PyResult<Vec<i64>> {
    nimbus::tasks::parse_frames(frames).map_err(PyValueError::new_err)
}

/// `n` crops `(x0, y0, x1, y1)` that tile a `width` x `height` image
/// exactly (`nimbus render --print-tasks --tiles N`).
#[pyfunction]
pub fn tile_crops(width: u32, height: u32, n: u32) -> Vec<(u32, u32, u32, u32)> {
    nimbus::tasks::tile_crops(width, height, n).iter().map(|c| (c.x0, c.y0, c.x1, c.y1)).collect()
}

/// Where tile `i` of the image `output` goes (`NAME.tileI.exr` beside it).
#[pyfunction]
pub fn tile_output(output: PathBuf, i: usize) -> String {
    nimbus::tasks::tile_output(&output, i).display().to_string()
}

/// `path` with its frame tokens (`$F`, `$F2`..`$F6`, `####`) for `frame`,
/// as scene paths resolve.
#[pyfunction]
#[pyo3(signature = (path, frame))]
pub fn resolve_frame(path: &str, frame: Option<i64>) -> PyResult<String> {
    nimbus_runtime::scene_file::frames::resolve(path, frame).map_err(PyValueError::new_err)
}
