//! Benchmarks live in `benches/benches/`; this library is empty on purpose so the package can
//! hold them.
