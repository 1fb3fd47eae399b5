//! `nimbus._nimbus`: the Python bindings. Every function here converts
//! Python values to the `nimbus` crate's inputs, calls the crate (the same
//! functions the CLI calls), and converts the results back; nothing of
//! rendering, shading or file handling is implemented here.
//!
//! Invariants:
//! - Bad input raises a Python exception naming the argument and what was
//!   expected (`TypeError` for a wrong type or dtype, `ValueError` for a
//!   wrong shape or value, `FileNotFoundError` for a missing file,
//!   `nimbus.ShaderError` / `nimbus.SceneError` with located diagnostics);
//!   no input panics or aborts the interpreter.
//! - Long work (rendering, shading, loading fields) runs with the GIL
//!   released.
//! - Arrays out are new numpy arrays owned by Python; arrays in are read
//!   (converted to contiguous copies where needed) and never kept.
//! - Every public function, class and method has a docstring (the `///`
//!   comments here) naming each parameter, and a signature `help()`
//!   shows; `nimbus/_nimbus.pyi` types them (python/tests/test_stubs.py
//!   and test_docs.py hold both to the module).
//!
//! Modules, each importing only those above it: `convert` (values both
//! ways), `errors` (the exceptions), `options` (the render keyword
//! arguments: `nimbus render`'s flags), `farm` (the farm's command line),
//! `image` (`Image`, `read_exr`), `render` (`render`, `scene_info`),
//! `volume` (`open_volume`, `VolumeFile`, `write_f3d`), `shader`
//! (`Shader`) and `tasks` (`merge` and the farm's task helpers).

use pyo3::prelude::*;

mod convert;
mod errors;
mod options;
mod farm;
mod image;
mod render;
mod volume;
mod shader;
mod tasks;

/// The compiled half of the ``nimbus`` package: ``import nimbus`` re-exports
/// everything public here (see ``help(nimbus)``).
#[pymodule]
fn _nimbus(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("ShaderError", py.get_type::<errors::ShaderError>())?;
    m.add("SceneError", py.get_type::<errors::SceneError>())?;
    m.add_class::<errors::Diagnostic>()?;
    m.add_class::<image::Image>()?;
    m.add_class::<shader::Shader>()?;
    m.add_class::<volume::VolumeFile>()?;
    m.add_function(wrap_pyfunction!(render::render, m)?)?;
    m.add_function(wrap_pyfunction!(image::read_exr, m)?)?;
    m.add_function(wrap_pyfunction!(render::scene_info, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::merge, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::parse_frames, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::tile_crops, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::tile_output, m)?)?;
    m.add_function(wrap_pyfunction!(tasks::resolve_frame, m)?)?;
    m.add_function(wrap_pyfunction!(farm::farm_args, m)?)?;
    m.add_function(wrap_pyfunction!(volume::open_volume, m)?)?;
    m.add_function(wrap_pyfunction!(volume::write_f3d, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
