//! `nimbus.Image` (a finished render as numpy arrays, written and shown as
//! the CLI writes it) and `nimbus.read_exr`.
//!
//! `Image.beauty` holds the film's `R G B A` channels bit for bit, `write`
//! writes the CLI's bytes, and `_repr_png_` (what Jupyter shows) is the
//! CLI's PNG (`nimbus::render::png_bytes`), so a notebook shows exactly
//! the quick look `nimbus render` writes.

use std::path::PathBuf;

use nimbus_runtime::film::{Film, LIGHT_GROUP_PREFIX};
use nimbus_runtime::render::RenderStats;
use nimbus_runtime::settings::RenderSettings;
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::convert;

/// A rendered image, as `nimbus.render` returns it.
///
/// Attributes
/// ----------
/// beauty : numpy.ndarray
///     (height, width, 4) float32: the linear R, G, B, A channels, bit for
///     bit those of the EXR ``nimbus render`` writes.
/// aovs : dict[str, numpy.ndarray]
///     Each AOV by name as a (height, width, 3) float32 array, and
///     ``sample_count`` as (height, width): the samples each pixel took;
///     with ``[output] depth = true`` also ``depth``, ``volume_depth`` and
///     ``opacity``, (height, width) each.
/// light_groups : dict[str, numpy.ndarray]
///     Each light group (``[[lights]] group``, ``[[volumes]]
///     light_group``; ``default`` for the rest) by name as a (height,
///     width, 3) float32 array, the EXR's ``light_<name>`` layer; they sum
///     to the beauty's RGB. Empty when the scene names no group.
/// summary : dict
///     The figures of the summary ``nimbus render`` prints (``samples``,
///     ``spp_min``, ``rel_rmse``, ``times``, ... and ``text``, the summary
///     itself).
/// width, height : int
///     The image size in pixels (of the crop, for a cropped render).
///
/// In a notebook the image shows itself (``_repr_png_``) as the sRGB PNG
/// ``nimbus render`` writes; ``write()`` writes the CLI's files.
///
/// Example
/// -------
/// >>> img = nimbus.render("examples/fog_box.toml", spp=4)
/// >>> img.width, img.height
/// (320, 200)
/// >>> img.write("fog_box.png")
/// ['fog_box.png']
#[pyclass(module = "nimbus", frozen)]
pub struct Image {
    film: Film,
    settings: RenderSettings,
    /// The render's summary figures for the EXR header, as the CLI writes
    /// them (`merge::summary_attr`), so `write` gives the CLI's bytes.
    header_summary: String,
    /// (height, width, 4) float32 RGBA, the EXR's channels bit for bit.
    #[pyo3(get)]
    beauty: Py<PyAny>,
    /// AOV name to a (height, width, 3) float32 array, and
    /// ``sample_count`` (height, width).
    #[pyo3(get)]
    aovs: Py<PyDict>,
    /// Light group name to a (height, width, 3) float32 array.
    #[pyo3(get)]
    light_groups: Py<PyDict>,
    /// The summary's figures (``nimbus render``'s end-of-render summary).
    #[pyo3(get)]
    summary: Py<PyDict>,
}

impl Image {
    /// The image of a finished render: its film as arrays, `summary` the
    /// figures' dict.
    pub fn new(
        py: Python<'_>,
        film: Film,
        settings: RenderSettings,
        stats: &RenderStats,
        summary: Bound<'_, PyDict>,
    ) -> PyResult<Image> {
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
        let light_groups = PyDict::new(py);
        for (name, _) in &channels {
            let Some(base) = name.strip_suffix(".R") else { continue };
            let group =
                base.strip_prefix(LIGHT_GROUP_PREFIX).filter(|g| film.light_groups.iter().any(|n| n == g));
            let mut rgb = vec![0f32; w * h * 3];
            for (c, n) in ["R", "G", "B"].iter().enumerate() {
                if let Some(v) = get(&format!("{base}.{n}")) {
                    for (i, x) in v.iter().enumerate() {
                        rgb[i * 3 + c] = *x;
                    }
                }
            }
            let rgb = convert::array(py, rgb, &[h, w, 3])?;
            match group {
                Some(g) => light_groups.set_item(g, rgb)?,
                None => aovs.set_item(base, rgb)?,
            }
        }
        for name in ["sample_count", "depth", "volume_depth", "opacity"] {
            if let Some(v) = get(name) {
                aovs.set_item(name, convert::array(py, v.to_vec(), &[h, w])?)?;
            }
        }
        Ok(Image {
            header_summary: nimbus_runtime::output::merge::summary_attr(stats),
            settings,
            film,
            beauty,
            aovs: aovs.unbind(),
            light_groups: light_groups.unbind(),
            summary: summary.unbind(),
        })
    }
}

#[pymethods]
impl Image {
    /// Writes the image as ``nimbus render`` writes it; returns the paths
    /// written.
    ///
    /// Parameters
    /// ----------
    /// path : str | os.PathLike, optional
    ///     Where to write: a ``.png`` path gets the 8-bit sRGB quick look,
    ///     any other the multi-channel EXR (f16 channels when the scene
    ///     says ``half``) with the summary's figures in its header. Without
    ///     a path: the scene's ``[output]`` files (EXR and/or PNG, or
    ///     ``output=`` of the render).
    ///
    /// Returns
    /// -------
    /// list[str]
    ///     The files written, byte for byte the CLI's.
    ///
    /// Raises
    /// ------
    /// ValueError
    ///     No path, and the scene names no output.
    /// OSError
    ///     A file could not be written (nothing is left half-written).
    ///
    /// Example
    /// -------
    /// >>> img.write("out.exr")
    /// ['out.exr']
    #[pyo3(signature = (path=None))]
    fn write(&self, py: Python<'_>, path: Option<PathBuf>) -> PyResult<Vec<String>> {
        if self.settings.exr.is_none() && self.settings.png.is_none() && path.is_none() {
            return Err(PyValueError::new_err(
                "the scene names no output ([output] exr/png); pass a path to write()",
            ));
        }
        let results = py.detach(|| match path {
            Some(p) => {
                // As the scene's outputs are written (denoised when asked),
                // to the one file named.
                let mut st = self.settings.clone();
                let png = p.extension().is_some_and(|e| e.eq_ignore_ascii_case("png"));
                (st.exr, st.png) = if png { (None, Some(p)) } else { (Some(p), None) };
                nimbus::render::write_outputs(&st, &self.film, &self.header_summary)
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

    /// The image as PNG bytes, for Jupyter and IPython to display.
    ///
    /// Exactly the bytes of the PNG ``nimbus render`` writes for this
    /// render (``write("x.png")``): the beauty clamped to [0, 1] and
    /// encoded 8-bit sRGB, no other tone mapping.
    ///
    /// Returns
    /// -------
    /// bytes
    ///     A PNG of ``width`` x ``height`` RGB pixels.
    fn _repr_png_<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let bytes = py.detach(|| nimbus::render::png_bytes(&self.film)).map_err(PyValueError::new_err)?;
        Ok(PyBytes::new(py, &bytes))
    }

    /// The beauty denoised by Intel Open Image Denoise, as ``nimbus render
    /// --denoise`` writes it (installed into Nimbus's cache on first use
    /// when missing).
    ///
    /// Returns
    /// -------
    /// numpy.ndarray
    ///     (height, width, 3) float32 linear RGB.
    ///
    /// Raises
    /// ------
    /// RuntimeError
    ///     OIDN could not be found, installed or run.
    fn denoise<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.film.width as usize, self.film.height as usize);
        let rgb = py.detach(|| nimbus::render::denoise(&self.film)).map_err(PyRuntimeError::new_err)?;
        convert::array(py, rgb.into_iter().flatten().collect(), &[h, w, 3])
    }

    /// The image width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.film.width
    }

    /// The image height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.film.height
    }

    fn __repr__(&self) -> String {
        format!("<nimbus.Image {}x{}>", self.film.width, self.film.height)
    }
}

/// Reads every channel of an EXR's first layer.
///
/// As Nimbus's own tests read images: each channel of the data window as
/// a float32 array, f16 channels widened exactly.
///
/// Parameters
/// ----------
/// path : str | os.PathLike
///     The EXR file.
///
/// Returns
/// -------
/// dict[str, numpy.ndarray]
///     Channel name (``R``, ``G``, ``B``, ``A``, ``emission.R``,
///     ``sample_count``, ...) to a (height, width) float32 array.
///
/// Raises
/// ------
/// FileNotFoundError
///     The file does not exist.
/// OSError
///     The file is not a readable EXR.
///
/// Example
/// -------
/// >>> ch = nimbus.read_exr("out.exr")
/// >>> ch["R"].shape
/// (180, 320)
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
