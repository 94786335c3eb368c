//! The coupling crate: scenes, the stage pipeline that composes mechanics, pore mesh, flow and
//! heat (spec §5, paper Fig. 5), diagnostics, output, and the `porefrac` binary.

pub mod output;

/// Version of the porefrac workspace (from Cargo).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
