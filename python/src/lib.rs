use pyo3::prelude::*;

#[pymodule]
fn _nimbus(_m: &Bound<'_, PyModule>) -> PyResult<()> {
    Ok(())
}
