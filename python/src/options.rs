//! The keyword arguments `nimbus.render` and `nimbus.scene_info` share:
//! the `nimbus render` flags ([`nimbus::render::Flags`]) under Python
//! names (`resolution` for `--res`, the others as the flag with `_` for
//! `-`), checked with the CLI's ranges and turned into the library's
//! render [`Options`]. [`flags_kwargs`] goes the other way, for the farm:
//! flags parsed from a command line become these keyword arguments.

use std::path::PathBuf;

use nimbus::render::{Flags, MAX_SPP, Options};
use nimbus_runtime::field::coarse;
use nimbus_runtime::settings::Crop;
use nimbus_runtime::settings::quality::Quality;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

use crate::convert;

/// The render keyword arguments of one call, as Python gave them.
#[derive(Default)]
pub struct RenderKwargs<'py> {
    pub spp: Option<i64>,
    pub resolution: Option<(i64, i64)>,
    pub seed: Option<u64>,
    pub threads: Option<usize>,
    pub quality: Option<String>,
    pub set: Option<Bound<'py, PyAny>>,
    pub frame: Option<i64>,
    pub crop: Option<(i64, i64, i64, i64)>,
    pub target_error: Option<f64>,
    pub min_spp: Option<i64>,
    pub max_spp: Option<i64>,
    pub time_limit: Option<f64>,
    pub preview: bool,
    pub field_level: Option<i64>,
    pub output: Option<PathBuf>,
    pub denoise: bool,
}

/// A samples-per-pixel count in `1..=MAX_SPP` (`--spp`, `--min-spp`,
/// `--max-spp`).
fn spp_count(name: &str, v: Option<i64>) -> PyResult<Option<u32>> {
    match v {
        None => Ok(None),
        Some(s) if (1..=MAX_SPP as i64).contains(&s) => Ok(Some(s as u32)),
        Some(s) => Err(PyValueError::new_err(format!("{name}: must be 1..={MAX_SPP}, got {s}"))),
    }
}

/// A quality preset by name.
fn quality(q: &str) -> PyResult<Quality> {
    Quality::parse(q).ok_or_else(|| {
        PyValueError::new_err(format!("quality: unknown `{q}` (expected {})", Quality::names()))
    })
}

/// A positive, finite number of `--target-error` / `--time-limit`.
fn positive(name: &str, v: Option<f64>) -> PyResult<Option<f32>> {
    match v {
        None => Ok(None),
        Some(x) if x > 0.0 && (x as f32).is_finite() => Ok(Some(x as f32)),
        Some(x) => Err(PyValueError::new_err(format!("{name}: expected a positive number, got {x}"))),
    }
}

/// `set` as the CLI's `--set key.path=value` strings: a dict's values
/// become TOML; a list of `"KEY=VALUE"` strings is taken as `--set` takes
/// it.
fn set_strings(set: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if let Ok(d) = set.cast::<PyDict>() {
        let mut out = Vec::new();
        for (k, v) in d.iter() {
            let k: String = k.extract().map_err(|_| PyTypeError::new_err("set: keys must be strings"))?;
            let v = convert::to_toml(&v, &format!("set[{k:?}]"))?;
            out.push(format!("{k}={v}"));
        }
        return Ok(out);
    }
    let items = (set.is_instance_of::<PyList>() || set.is_instance_of::<PyTuple>())
        .then(|| set.extract::<Vec<String>>().ok())
        .flatten();
    items.ok_or_else(|| {
        PyTypeError::new_err(format!(
            "set: expected a dict of key to value or a list of \"KEY=VALUE\" strings, got {}",
            set.get_type().name().map(|n| n.to_string()).unwrap_or_default()
        ))
    })
}

impl RenderKwargs<'_> {
    /// The library's render options, each value checked as the CLI checks
    /// its flag (`ValueError` naming the argument otherwise).
    pub fn options(&self) -> PyResult<Options> {
        let mut opts = Options::default();
        let ov = &mut opts.overrides;
        if let Some(f) = self.frame {
            if !(-nimbus_runtime::build::MAX_FRAME..=nimbus_runtime::build::MAX_FRAME).contains(&f) {
                return Err(PyValueError::new_err(format!("frame: {f} is out of range")));
            }
            ov.frame = Some(f);
        }
        if let Some((x0, y0, x1, y1)) = self.crop {
            let text = format!("{x0},{y0},{x1},{y1}");
            ov.crop = Some(Crop::parse(&text).map_err(|e| PyValueError::new_err(format!("crop: {e}")))?);
        }
        ov.spp = spp_count("spp", self.spp)?;
        if let Some((w, h)) = self.resolution {
            let (w, h) = match (u32::try_from(w), u32::try_from(h)) {
                (Ok(w), Ok(h)) => (w, h),
                _ => return Err(PyValueError::new_err(format!("resolution: got ({w}, {h})"))),
            };
            nimbus::render::check_resolution(w, h)
                .map_err(|e| PyValueError::new_err(format!("resolution: {e}")))?;
            ov.resolution = Some((w, h));
        }
        ov.seed = self.seed;
        ov.threads = self.threads;
        ov.quality = self.quality.as_deref().map(quality).transpose()?;
        if let Some(s) = &self.set {
            ov.set = set_strings(s)?;
        }
        ov.target_error = positive("target_error", self.target_error)?;
        ov.min_spp = spp_count("min_spp", self.min_spp)?;
        ov.max_spp = spp_count("max_spp", self.max_spp)?;
        ov.time_limit = positive("time_limit", self.time_limit)?;
        ov.output = self.output.clone();
        ov.denoise = self.denoise;
        opts.preview = self.preview;
        opts.field_level = match self.field_level {
            None => None,
            Some(k) if (0..=coarse::MAX_LEVEL as i64).contains(&k) => Some(k as u32),
            Some(k) => {
                return Err(PyValueError::new_err(format!(
                    "field_level: must be 0..={}, got {k}",
                    coarse::MAX_LEVEL
                )));
            }
        };
        Ok(opts)
    }
}

/// Parsed `nimbus render` flags as the keyword arguments of
/// `nimbus.render` that mean the same (only the flags given).
pub fn flags_kwargs<'py>(py: Python<'py>, f: &Flags) -> PyResult<Bound<'py, PyDict>> {
    fn put<'py, T: IntoPyObject<'py>>(d: &Bound<'py, PyDict>, key: &str, v: Option<T>) -> PyResult<()> {
        match v {
            Some(v) => d.set_item(key, v),
            None => Ok(()),
        }
    }
    let d = PyDict::new(py);
    put(&d, "spp", f.spp)?;
    put(&d, "resolution", f.res)?;
    put(&d, "seed", f.seed)?;
    put(&d, "threads", f.threads)?;
    put(&d, "output", f.output.as_ref().map(|p| p.display().to_string()))?;
    put(&d, "set", (!f.set.is_empty()).then(|| f.set.clone()))?;
    put(&d, "quality", f.quality.map(|q| q.name()))?;
    put(&d, "target_error", f.target_error.map(f64::from))?;
    put(&d, "min_spp", f.min_spp)?;
    put(&d, "max_spp", f.max_spp)?;
    put(&d, "time_limit", f.time_limit.map(f64::from))?;
    put(&d, "preview", f.preview.then_some(true))?;
    put(&d, "field_level", f.field_level)?;
    put(&d, "crop", f.crop.map(|c| (c.x0, c.y0, c.x1, c.y1)))?;
    put(&d, "denoise", f.denoise.then_some(true))?;
    Ok(d)
}
