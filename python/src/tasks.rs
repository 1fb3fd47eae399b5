//! Cutting a shot into farm tasks and assembling them (`nimbus::tasks`,
//! `nimbus merge`): `nimbus.parse_frames`, `tile_crops`, `tile_output`,
//! `resolve_frame` and `merge`, which `python -m nimbus.farm` is built
//! from and a user's own farm script can use too.

use std::path::PathBuf;

use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Assembles crops of one render into the whole image (``nimbus merge``).
///
/// The result is bit-identical to rendering the image whole (every pixel
/// of a crop is the whole render's), and its header adds up the crops'
/// summary figures.
///
/// Parameters
/// ----------
/// inputs : list[str | os.PathLike]
///     The crops' EXRs (``nimbus.render(..., crop=...).write(path)`` or
///     ``nimbus render --crop``), of one render, covering it exactly.
/// output : str | os.PathLike
///     The whole image's EXR, written atomically.
///
/// Returns
/// -------
/// dict
///     ``width``, ``height`` (the whole image), ``crops`` (how many were
///     merged) and ``summary`` (the added-up figures, as text).
///
/// Raises
/// ------
/// ValueError
///     Crops that overlap, leave gaps, or come from different renders
///     (nothing is written), or an unreadable input.
///
/// Example
/// -------
/// >>> nimbus.merge(["out.tile0.exr", "out.tile1.exr"], "out.exr")["crops"]
/// 2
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

/// The frames of a frame range, as ``nimbus render --frames`` reads it.
///
/// Parameters
/// ----------
/// frames : str
///     ``A-B`` (every frame from A to B) or ``A-BxSTEP`` (every STEPth);
///     a single frame ``A`` too. Frames may be negative.
///
/// Returns
/// -------
/// list[int]
///     The frames in order.
///
/// Raises
/// ------
/// ValueError
///     A malformed range, a step below 1, B before A, or more than
///     100000 frames.
///
/// Example
/// -------
/// >>> nimbus.parse_frames("1-9x4")
/// [1, 5, 9]
#[pyfunction]
pub fn parse_frames(frames: &str) -> PyResult<Vec<i64>> {
    nimbus::tasks::parse_frames(frames).map_err(PyValueError::new_err)
}

/// Crops that tile an image exactly, as ``nimbus render --print-tasks
/// --tiles N`` cuts it: ``n`` bands of rows (fewer when the image has
/// fewer rows).
///
/// Parameters
/// ----------
/// width : int
///     The image width in pixels.
/// height : int
///     The image height in pixels.
/// n : int
///     How many crops.
///
/// Returns
/// -------
/// list[tuple[int, int, int, int]]
///     Each crop as ``(x0, y0, x1, y1)`` in pixels, half-open: what
///     ``nimbus.render(..., crop=...)`` takes.
///
/// Example
/// -------
/// >>> nimbus.tile_crops(64, 48, 2)
/// [(0, 0, 64, 24), (0, 24, 64, 48)]
#[pyfunction]
pub fn tile_crops(width: u32, height: u32, n: u32) -> Vec<(u32, u32, u32, u32)> {
    nimbus::tasks::tile_crops(width, height, n).iter().map(|c| (c.x0, c.y0, c.x1, c.y1)).collect()
}

/// Where tile ``i`` of a frame's EXR goes: ``NAME.tileI.exr`` beside it,
/// as ``nimbus render --print-tasks`` names the tiles.
///
/// Parameters
/// ----------
/// output : str | os.PathLike
///     The whole frame's EXR.
/// i : int
///     The tile's index (0-based).
///
/// Returns
/// -------
/// str
///     The tile's path.
///
/// Example
/// -------
/// >>> nimbus.tile_output("renders/shot.0001.exr", 2)
/// 'renders/shot.0001.tile2.exr'
#[pyfunction]
pub fn tile_output(output: PathBuf, i: usize) -> String {
    nimbus::tasks::tile_output(&output, i).display().to_string()
}

/// A path with its frame tokens replaced, as scene paths and ``-o``
/// resolve them.
///
/// Parameters
/// ----------
/// path : str
///     A path that may hold ``$F`` (the frame), ``$F2`` to ``$F6`` (zero
///     padded to that many characters, the sign included) or a run of
///     ``#`` (padded to as many as the run: ``####`` gives ``0007``).
/// frame : int | None
///     The frame; ``None`` leaves a path without tokens as it is.
///
/// Returns
/// -------
/// str
///     The path for that frame.
///
/// Raises
/// ------
/// ValueError
///     The path holds a token and ``frame`` is None, or a malformed token.
///
/// Example
/// -------
/// >>> nimbus.resolve_frame("smoke.$F4.vdb", 12)
/// 'smoke.0012.vdb'
#[pyfunction]
#[pyo3(signature = (path, frame))]
pub fn resolve_frame(path: &str, frame: Option<i64>) -> PyResult<String> {
    nimbus_runtime::scene_file::frames::resolve(path, frame).map_err(PyValueError::new_err)
}
