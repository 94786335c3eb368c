//! The coupling crate: scenes, the stage pipeline that composes mechanics, pore mesh, flow and
//! heat (spec §5, paper Fig. 5), diagnostics, output, and the `porefrac` binary.
//!
//! Entry points: [`Scene`] (parse and validate a TOML scene) and [`Simulation`] (prepare the
//! specimen a scene describes and drive it step by step).

pub mod check;
pub mod checkpoint;
pub mod cli;
pub mod coupled;
pub mod coupled_heat;
pub mod error;
pub mod flow_counters;
pub mod flow_network;
pub mod force_cells;
pub mod fracture;
pub mod heat_graph;
pub mod permeability;
pub mod progress;
pub mod run_files;
pub mod run_loop;
pub mod run_output;
pub mod s2s_aperture;
pub mod scene;
pub mod simulation;
pub mod stage_times;
pub mod steady_refine;
pub mod stress_strain;
pub mod summary;
pub mod thermal_expansion;
mod vp_touch;

pub use checkpoint::{read_checkpoint, write_checkpoint};
pub use error::HfError;
pub use scene::Scene;
pub use simulation::{Simulation, StageKind, Stop, StopReason};
pub use summary::Summary;

pub mod output;

/// Version of the porefrac workspace (from Cargo).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
