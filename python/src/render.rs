//! `nimbus.render` and `nimbus.scene_info`.
//!
//! The scene loads and renders through `nimbus::render` exactly as `nimbus
//! render` does, so at the same settings `Image.beauty` holds the EXR's
//! `R G B A` channels bit for bit (f32 EXRs; a `half` EXR holds them
//! rounded to f16). The keyword arguments are `nimbus render`'s flags
//! (`crate::options`).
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
use nimbus_runtime::render::{Observer, TileProgress};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyString};

use crate::convert;
use crate::errors;
use crate::image::Image;
use crate::options::RenderKwargs;

/// How often the calling thread checks signals and reports progress.
const TICK: Duration = Duration::from_millis(50);

/// Renders a scene as ``nimbus render`` does and returns the image.
///
/// The scene loads and renders through the same library as the command
/// line, so at the same settings ``Image.beauty`` holds the R, G, B, A
/// channels of the EXR ``nimbus render`` writes, bit for bit. Each keyword
/// argument but ``progress`` is a ``nimbus render`` flag with the flag's
/// meaning and range (``resolution`` is ``--res``; the others are the
/// flag's name with ``_`` for ``-``); ``None``, the default, keeps the
/// scene's own value. The render runs with the GIL released.
///
/// Parameters
/// ----------
/// scene : str | os.PathLike | dict
///     A scene TOML file, or a dict of the same structure (its relative
///     paths then resolve in the working directory).
/// spp : int, optional
///     Samples per pixel, 1 to 65536 (``--spp``).
/// resolution : tuple[int, int], optional
///     Image size ``(width, height)``: 1x1 to 65536x65536 and at most
///     2**28 pixels (``--res WxH``).
/// seed : int, optional
///     Random seed (``--seed``).
/// threads : int, optional
///     Render threads; 0 for all cores (``--threads``).
/// quality : str, optional
///     Quality preset: ``"preview"``, ``"draft"``, ``"production"`` or
///     ``"reference"`` (``--quality``); explicit arguments such as ``spp``
///     override it.
/// set : dict | list[str], optional
///     Override any scene key (``--set``): a dict of ``"key.path"`` to
///     value, e.g. ``{"render.spp": 64, "lights.0.intensity": [1, 2, 3]}``,
///     or ``"KEY=VALUE"`` strings as ``--set`` takes them (the value read
///     as TOML, else as a bare string).
/// progress : callable, optional
///     Called on the calling thread with the fraction done, a float rising
///     from 0 to 1.0 (the last call); an exception it raises stops the
///     render and is raised here.
/// frame : int, optional
///     The frame ``$F``, ``$F4`` and ``####`` in the scene's paths resolve
///     to (``--frame``; replaces ``[render] frame``).
/// crop : tuple[int, int, int, int], optional
///     Render only the window ``(x0, y0, x1, y1)`` in pixels, half-open
///     (``--crop``): its pixels are exactly the whole render's, and
///     ``nimbus.merge`` assembles crops written as EXRs.
/// target_error : float, optional
///     Adaptive sampling: stop each pixel when its estimated relative error
///     falls below this, e.g. 0.02 for 2% (``--target-error``).
/// min_spp : int, optional
///     Adaptive sampling: samples every pixel takes first, 1 to 65536
///     (``--min-spp``).
/// max_spp : int, optional
///     Cap on samples per pixel for adaptive and time-limited renders, 1
///     to 65536 (``--max-spp``; adaptive default: ``spp``).
/// time_limit : float, optional
///     Seconds: render whole progressive passes for this long and keep the
///     last complete one; the first pass always completes
///     (``--time-limit``).
/// preview : bool, default False
///     Quick look (``--preview``): the preview preset, the longer side at
///     most 160 pixels, coarse fields, outputs renamed
///     ``NAME.preview.EXT``; explicit arguments still win.
/// field_level : int, optional
///     Load every field at this coarse level, 0 to 10: voxels 2**K times
///     as large (``--field-level``).
/// output : str | os.PathLike, optional
///     Replaces the scene's EXR output, or its PNG output for a ``.png``,
///     that ``Image.write()`` writes (``-o``; frame tokens allowed).
/// denoise : bool, optional
///     ``Image.write()`` writes the beauty denoised by Intel Open Image
///     Denoise, the undenoised one kept as the EXR's ``noisy`` layer
///     (``--denoise``); ``Image.denoise()`` returns it as an array.
///
/// Returns
/// -------
/// Image
///     The rendered film: ``beauty``, ``aovs``, ``summary``, ``write()``.
///
/// Raises
/// ------
/// FileNotFoundError
///     The scene file does not exist.
/// SceneError
///     The scene does not load; ``.diagnostics`` locates the problem.
/// TypeError
///     An argument of the wrong type (``progress`` not callable, ...).
/// ValueError
///     An argument out of range, or the render failed.
/// KeyboardInterrupt
///     Ctrl-C during the render (raised once the tiles in flight finish).
///
/// Example
/// -------
/// >>> img = nimbus.render("examples/fog_box.toml", spp=16, resolution=(320, 180))
/// >>> img.beauty.shape
/// (180, 320, 4)
/// >>> img.write("fog_box.exr")
/// ['fog_box.exr']
#[pyfunction]
#[pyo3(signature = (
    scene, *, spp=None, resolution=None, seed=None, threads=None, quality=None, set=None, progress=None,
    frame=None, crop=None, target_error=None, min_spp=None, max_spp=None, time_limit=None, preview=false,
    field_level=None, output=None, denoise=false,
))]
#[allow(clippy::too_many_arguments)]
pub fn render<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    seed: Option<u64>,
    threads: Option<usize>,
    quality: Option<String>,
    set: Option<Bound<'py, PyAny>>,
    progress: Option<Py<PyAny>>,
    frame: Option<i64>,
    crop: Option<(i64, i64, i64, i64)>,
    target_error: Option<f64>,
    min_spp: Option<i64>,
    max_spp: Option<i64>,
    time_limit: Option<f64>,
    preview: bool,
    field_level: Option<i64>,
    output: Option<PathBuf>,
    denoise: bool,
) -> PyResult<Image> {
    let kwargs = RenderKwargs {
        spp,
        resolution,
        seed,
        threads,
        quality,
        set,
        frame,
        crop,
        target_error,
        min_spp,
        max_spp,
        time_limit,
        preview,
        field_level,
        output,
        denoise,
    };
    let opts = kwargs.options()?;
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

/// What a farm needs to cut a scene into tasks, without rendering it.
///
/// Loads the scene as ``nimbus.render`` would with the same arguments (so
/// a frame whose files are missing raises here) and reports its image
/// size and resolved outputs.
///
/// Parameters
/// ----------
/// scene : str | os.PathLike | dict
///     A scene TOML file, or a dict of the same structure.
/// spp, resolution, seed, threads, quality, set, frame, crop, target_error, min_spp, max_spp, time_limit, preview, field_level, output, denoise
///     As for ``nimbus.render`` (the ``nimbus render`` flags).
///
/// Returns
/// -------
/// dict
///     ``width``, ``height`` (the whole image, before any crop), ``spp``,
///     ``frame`` (None when the scene has none), ``exr`` and ``png`` (the
///     resolved output paths, or None) and ``render_id`` (16 hex digits
///     naming the render's pixels, as ``nimbus merge`` checks them).
///
/// Raises
/// ------
/// FileNotFoundError, SceneError, TypeError, ValueError
///     As for ``nimbus.render``.
///
/// Example
/// -------
/// >>> info = nimbus.scene_info("examples/fog_box.toml", preview=True)
/// >>> info["width"], info["height"], info["exr"]
/// (160, 100, 'examples/fog_box.preview.exr')
#[pyfunction]
#[pyo3(signature = (
    scene, *, spp=None, resolution=None, seed=None, threads=None, quality=None, set=None, frame=None,
    crop=None, target_error=None, min_spp=None, max_spp=None, time_limit=None, preview=false,
    field_level=None, output=None, denoise=false,
))]
#[allow(clippy::too_many_arguments)]
pub fn scene_info<'py>(
    py: Python<'py>,
    scene: &Bound<'py, PyAny>,
    spp: Option<i64>,
    resolution: Option<(i64, i64)>,
    seed: Option<u64>,
    threads: Option<usize>,
    quality: Option<String>,
    set: Option<Bound<'py, PyAny>>,
    frame: Option<i64>,
    crop: Option<(i64, i64, i64, i64)>,
    target_error: Option<f64>,
    min_spp: Option<i64>,
    max_spp: Option<i64>,
    time_limit: Option<f64>,
    preview: bool,
    field_level: Option<i64>,
    output: Option<PathBuf>,
    denoise: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let kwargs = RenderKwargs {
        spp,
        resolution,
        seed,
        threads,
        quality,
        set,
        frame,
        crop,
        target_error,
        min_spp,
        max_spp,
        time_limit,
        preview,
        field_level,
        output,
        denoise,
    };
    let opts = kwargs.options()?;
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

/// The fraction of a render done, kept as f64 bits for the thread that
/// reports it to Python ([`nimbus::render::fraction_done`]).
struct Fraction<'a> {
    settings: &'a nimbus_runtime::settings::RenderSettings,
    start: Instant,
    fraction: &'a AtomicU64,
}

impl Observer for Fraction<'_> {
    fn tile_done(&self, _label: &str, tp: TileProgress) {
        let f = nimbus::render::fraction_done(self.settings, tp, self.start.elapsed());
        self.fraction.fetch_max(f.to_bits(), Ordering::Relaxed);
    }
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
    let observe = Fraction { settings: &scene.settings, start, fraction: &fraction };
    let mut failure: Option<PyErr> = None;
    let mut last = -1.0f64;
    let result = py.detach(|| {
        let caller = std::thread::current();
        std::thread::scope(|s| {
            let worker = s.spawn(|| {
                let r = nimbus::render::render(&scene, &observe, &cancel);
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
    Image::new(py, film, scene.settings.clone(), &stats, summary)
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
