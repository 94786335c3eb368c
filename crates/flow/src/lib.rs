//! Two-phase (liquid + gas) flow through the virtual pore network (spec §3, paper Eqs. 10–29):
//! Peng–Robinson fluids with the Péneloux shift, the phase split of Eq. 29, two-layer channel
//! fluxes, explicit sub-cycled and implicit virtual-pore updates.

// `!(x > 0.0)` is used on purpose: unlike `x <= 0.0` it also rejects NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod eos;
pub mod error;
pub mod fluids;

pub use eos::{AlphaFunction, Branch, PengRobinson, PrAt, R_GAS};
pub use error::FlowError;
pub use fluids::{Fluids, SaturationPoint, SaturationTable};
pub mod aperture;
pub mod channel_flow;
pub mod explicit;
pub mod network;
pub mod phase_split;
mod split_memo;
pub mod state;
mod vex;

pub use aperture::ApertureLaw;
pub use channel_flow::{layer_conductances, poiseuille_flow, reynolds, two_layer, TwoLayerFlow};
pub use explicit::{ExplicitOptions, ExplicitReport, ExplicitSolver};
pub use network::{Channels, Links, Network, Reservoir};
pub use phase_split::{phase_split, EdgeState, PhaseSplit, SplitFailure};
pub use state::{EdgeCounts, FlowState};
pub mod implicit;
mod sparse;
pub mod steady;
mod tree_order;

pub use implicit::{ImplicitOptions, ImplicitReport, ImplicitSolver, LinearSolver};
pub mod pcg;
pub use pcg::Preconditioner;
pub use steady::{
    darcy_permeability, permeability_test, steady_single_phase, Permeability, SteadyFlow,
};
pub mod diagnostics;
pub mod synthetic;
pub use diagnostics::{channel_diagnostics, ChannelDiagnostics};
