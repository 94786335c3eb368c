//! Native module `porefrac._core`. Thin: it converts between Python/numpy and `hf`, nothing more.

use pyo3::prelude::*;

/// The native extension module of the `porefrac` Python package.
#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", hf::VERSION)?;
    Ok(())
}
