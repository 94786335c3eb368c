//! A thermal graph that has passed [`ThermalGraph::validate`]: the step functions take this, so
//! they need not re-check ~10⁵ indices and values every step, and can never panic on them.

use std::ops::Deref;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::ThermoError;
use crate::graph::{check_positive, ThermalGraph};

static NEXT_ID: AtomicU64 = AtomicU64::new(1);

fn fresh_id() -> u64 {
    NEXT_ID.fetch_add(1, Ordering::Relaxed)
}

/// A validated [`ThermalGraph`]. Read it through `Deref`; change it only through
/// [`ValidGraph::update`] (re-validates everything) or [`ValidGraph::set_channel_widths`] (the
/// per-step S2S aperture update, checks only the widths). Every change gives the graph a new
/// identity, which is how [`crate::HeatSolver`] knows when its cached conductances are stale.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidGraph {
    graph: ThermalGraph,
    id: u64,
    topology_id: u64,
}

impl ValidGraph {
    /// Validate and wrap.
    pub fn new(graph: ThermalGraph) -> Result<Self, ThermoError> {
        graph.validate()?;
        let id = fresh_id();
        Ok(Self {
            graph,
            id,
            topology_id: id,
        })
    }

    /// Change the graph with `f`, then re-validate; on error the change is rolled back.
    pub fn update(&mut self, f: impl FnOnce(&mut ThermalGraph)) -> Result<(), ThermoError> {
        let mut g = self.graph.clone();
        f(&mut g);
        g.validate()?;
        self.graph = g;
        self.id = fresh_id();
        self.topology_id = self.id;
        Ok(())
    }

    /// Replace the channel widths \[m\] (S2S apertures follow the contact stress every step,
    /// Eq. 8; T2T widths stay the edge lengths).
    pub fn set_channel_widths(&mut self, width: &[f64]) -> Result<(), ThermoError> {
        let n = self.graph.n_channels();
        if width.len() != n {
            return Err(ThermoError::LengthMismatch {
                field: "channels.width",
                expected: n,
                got: width.len(),
            });
        }
        check_positive("channels.width", width, true)?;
        self.graph.channels.width.copy_from_slice(width);
        self.id = fresh_id();
        Ok(())
    }

    /// The wrapped graph.
    pub fn graph(&self) -> &ThermalGraph {
        &self.graph
    }

    /// Unwrap.
    pub fn into_inner(self) -> ThermalGraph {
        self.graph
    }

    /// Identity of this graph version (changes with every modification).
    pub fn id(&self) -> u64 {
        self.id
    }

    /// Identity of everything but the channel widths (changes with [`ValidGraph::update`] only),
    /// so the per-step aperture update keeps the solid conductances cached.
    pub fn topology_id(&self) -> u64 {
        self.topology_id
    }
}

impl Deref for ValidGraph {
    type Target = ThermalGraph;
    fn deref(&self) -> &ThermalGraph {
        &self.graph
    }
}
