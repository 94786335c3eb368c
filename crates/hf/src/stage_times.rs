//! Wall-clock time spent in each stage of the coupled step, for the run summary: where a long
//! run's time goes, without a profiler.
//!
//! Timing costs two `Instant::now()` reads per stage and step (tens of ns against a step of
//! ~0.1–50 ms). Wall time is not part of the state: it is not checkpointed, so after a resume
//! the times cover this process only, and it never feeds back into the physics.

use serde::Serialize;
use std::time::Instant;

/// Seconds of wall time per stage of the coupled step (spec §5 / Fig. 5 order).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct StageTimes {
    /// (1) Fluid forces on the grains and the DEM step \[s\].
    pub mechanics: f64,
    /// (3) Moving the pore mesh and checking the remesh triggers \[s\].
    pub mesh_motion: f64,
    /// (3) Remeshes with their mass and energy transfer, and the network rebuilt on them \[s\].
    pub remesh: f64,
    /// (4) S2S apertures and the VP volume changes between remeshes \[s\].
    pub apertures: f64,
    /// (5) Sliver clusters mixed into one pore each, with the heat step this needs first
    /// (`network.sliver_clusters`; with heat, a heat step on every step that mixes) \[s\].
    pub clusters: f64,
    /// (5) The flow step, or between flow steps the pressures at fixed mass \[s\].
    pub flow: f64,
    /// (2, 6) Heat step and thermal expansion \[s\].
    pub heat: f64,
    /// (7) Fracture tracking \[s\].
    pub diagnostics: f64,
}

impl StageTimes {
    /// Sum over the stages \[s\].
    pub fn total(&self) -> f64 {
        self.mechanics
            + self.mesh_motion
            + self.remesh
            + self.apertures
            + self.clusters
            + self.flow
            + self.heat
            + self.diagnostics
    }
}

/// Charges the time since the last lap to one stage.
#[derive(Debug)]
pub(crate) struct Lap(Instant);

impl Lap {
    /// Starts timing now.
    pub(crate) fn start() -> Lap {
        Lap(Instant::now())
    }

    /// Adds the time since the last lap to `slot` and starts the next lap.
    pub(crate) fn to(&mut self, slot: &mut f64) {
        let now = Instant::now();
        *slot += now.duration_since(self.0).as_secs_f64();
        self.0 = now;
    }
}
