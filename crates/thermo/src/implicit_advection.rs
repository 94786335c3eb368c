//! Backward-Euler upwind advection of the fluid energy: the first half of a
//! [`Scheme::Implicit`](crate::Scheme) step.
//!
//! Explicit upwind advection must sub-step below `C_i / Σ_out ṁ c_p` (Eq. 39's limit), and a
//! crushed sliver VP that the flow passes through (2e-16 m³ holding 2e-13 kg while it carries
//! 1e-5 kg/s) puts that limit at ~3e-11 s: the coupled reference run then spent ~300 heat
//! sub-steps per flow step there (docs/coupling.md, "Session 9"). Backward Euler has no limit:
//! per VP, with the masses already at the step's end,
//!
//! `(C_i' + Δt Σ_out |ṁ| c_p,i) θ_i − Δt Σ_in |ṁ| c_p,up θ_up = E_i + Δt·(reservoir inflow)`,
//!
//! `θ = T − T_ref`, the same upwind faces as [`crate::rates`]. The matrix is an M-matrix (each
//! row's diagonal exceeds its inflows by `C_i ≥ 0`), so `θ` is a convex combination of the old
//! temperatures and the inflow temperatures: no overshoot, whatever `Δt`. Because the fluxes
//! come from pressure differences, the flow graph has no cycles, and one Gauss–Seidel sweep in
//! its topological order (Kahn's) solves the system exactly; cells on a cycle (fluxes summed
//! over several flow steps whose directions differ) are appended and swept until converged.
//! The caller then takes the advection rates *at these temperatures* through the ordinary
//! face loop, so energy stays conserved face by face to round-off.

use crate::coefficients::{upwind, Coefficients};
use crate::error::ThermoError;
use crate::fluxes::FluidFluxes;
use crate::graph::ThermalGraph;
use crate::state::ThermalState;

/// Work arrays of the implicit advection solve (reused between steps).
#[derive(Debug, Clone, Default)]
pub(crate) struct ImplicitAdvection {
    /// Per VP `C_i' + Δt Σ_out |ṁ| c_p,i` [J/K].
    diag: Vec<f64>,
    /// Per VP `E_i + Δt·(reservoir enthalpy inflow)` \[J\].
    rhs: Vec<f64>,
    /// Inflow faces per VP (CSR over the downstream VP): upstream VP and `Δt |ṁ| c_p,up` [J/K].
    in_ptr: Vec<u32>,
    in_up: Vec<u32>,
    in_w: Vec<f64>,
    /// Outflow faces per VP (CSR over the upstream VP): downstream VP, for the ordering.
    out_ptr: Vec<u32>,
    out_down: Vec<u32>,
    /// One face per phase and channel with a nonzero flux: (upstream, downstream, weight).
    faces: Vec<(u32, u32, f64)>,
    /// Fill cursors of the outflow CSR.
    out_cur: Vec<u32>,
    /// Sweep order: topological, then the VPs on cycles in index order.
    order: Vec<u32>,
    indeg: Vec<u32>,
    /// Whether a VP is pinned to its old temperature (drained: no capacity, no outflow).
    pinned: Vec<bool>,
}

impl ImplicitAdvection {
    /// Solves the advection step for the VP temperatures \[K\] into `t_out`. `work` holds the
    /// masses at the step's end and the energies and temperatures at its start; `dt` \[s\];
    /// sweeps on cycles stop when no temperature changes by more than `tolerance` \[K\].
    /// Returns the sweeps made.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        graph: &ThermalGraph,
        c: &Coefficients,
        fluxes: &FluidFluxes<'_>,
        work: &ThermalState,
        dt: f64,
        tolerance: f64,
        max_sweeps: usize,
        t_out: &mut Vec<f64>,
    ) -> Result<usize, ThermoError> {
        let nf = graph.n_fluid;
        let tr = graph.t_ref;
        let (cpl, cpg) = (&c.cp_liquid, &c.cp_gas);
        self.diag.clear();
        self.diag.extend(
            work.liquid_mass[..nf]
                .iter()
                .zip(&work.gas_mass[..nf])
                .enumerate()
                .map(|(i, (mq, mp))| (mq * cpl[i] + mp * cpg[i]).max(0.0)),
        );
        self.rhs.clear();
        self.rhs.extend_from_slice(&work.fluid_energy[..nf]);
        self.faces.clear();
        let ch = &graph.channels;
        for k in 0..ch.a.len() {
            let (a, b) = (ch.a[k] as usize, ch.b[k] as usize);
            for (f, cp) in [
                (fluxes.channel_liquid[k], cpl),
                (fluxes.channel_gas[k], cpg),
            ] {
                if f != 0.0 {
                    let (up, down) = upwind(f, a, b);
                    let w = dt * f.abs() * cp[up];
                    self.diag[up] += w;
                    self.faces.push((up as u32, down as u32, w));
                }
            }
        }
        let res = &graph.reservoirs;
        for r in 0..res.vp.len() {
            let v = res.vp[r] as usize;
            for (f, c_res, cp) in [
                (fluxes.reservoir_liquid[r], c.cp_res_liquid[r], cpl),
                (fluxes.reservoir_gas[r], c.cp_res_gas[r], cpg),
            ] {
                if f >= 0.0 {
                    self.rhs[v] += dt * f * c_res * (res.temperature[r] - tr);
                } else {
                    self.diag[v] += dt * (-f) * cp[v];
                }
            }
        }
        // CSR of the faces by downstream (inflows) and by upstream (for Kahn's order).
        self.in_ptr.clear();
        self.in_ptr.resize(nf + 1, 0);
        self.out_ptr.clear();
        self.out_ptr.resize(nf + 1, 0);
        for &(up, down, _) in &self.faces {
            self.in_ptr[down as usize + 1] += 1;
            self.out_ptr[up as usize + 1] += 1;
        }
        for i in 0..nf {
            self.in_ptr[i + 1] += self.in_ptr[i];
            self.out_ptr[i + 1] += self.out_ptr[i];
        }
        let nfaces = self.faces.len();
        self.in_up.resize(nfaces, 0);
        self.in_w.resize(nfaces, 0.0);
        self.out_down.resize(nfaces, 0);
        // Fill with running cursors (taken from the pointer arrays, restored after).
        self.indeg.clear();
        self.indeg.extend_from_slice(&self.in_ptr[..nf]);
        self.out_cur.clear();
        self.out_cur.extend_from_slice(&self.out_ptr[..nf]);
        for &(up, down, w) in &self.faces {
            let s = &mut self.indeg[down as usize];
            self.in_up[*s as usize] = up;
            self.in_w[*s as usize] = w;
            *s += 1;
            let o = &mut self.out_cur[up as usize];
            self.out_down[*o as usize] = down;
            *o += 1;
        }
        // Kahn's algorithm; a self-loop cannot occur (a channel joins two VPs).
        for i in 0..nf {
            self.indeg[i] = self.in_ptr[i + 1] - self.in_ptr[i];
        }
        self.order.clear();
        self.order
            .extend((0..nf as u32).filter(|&i| self.indeg[i as usize] == 0));
        let mut head = 0;
        while head < self.order.len() {
            let u = self.order[head] as usize;
            head += 1;
            for e in self.out_ptr[u]..self.out_ptr[u + 1] {
                let d = self.out_down[e as usize] as usize;
                self.indeg[d] -= 1;
                if self.indeg[d] == 0 {
                    self.order.push(d as u32);
                }
            }
        }
        let acyclic = self.order.len() == nf;
        if !acyclic {
            self.order
                .extend((0..nf as u32).filter(|&i| self.indeg[i as usize] > 0));
        }
        // A VP drained to round-off keeps its old temperature (as in the energy update).
        self.pinned.clear();
        self.pinned.extend((0..nf).map(|i| {
            let scale = c.cap_fluid_start[i] + dt * c.throughput[i];
            // `<=` is false for NaN, which then fails the finiteness check below.
            self.diag[i] <= 1e-12 * scale
        }));
        t_out.clear();
        t_out.extend_from_slice(&work.fluid_temperature[..nf]);
        let mut sweeps = 0;
        loop {
            sweeps += 1;
            let mut change: f64 = 0.0;
            for &i in &self.order {
                let i = i as usize;
                if self.pinned[i] {
                    continue;
                }
                let mut s = self.rhs[i];
                for e in self.in_ptr[i] as usize..self.in_ptr[i + 1] as usize {
                    s += self.in_w[e] * (t_out[self.in_up[e] as usize] - tr);
                }
                let t = tr + s / self.diag[i];
                change = change.max((t - t_out[i]).abs());
                t_out[i] = t;
            }
            if !change.is_finite() {
                let i = (0..nf).find(|&i| !t_out[i].is_finite()).unwrap_or(0);
                return Err(ThermoError::InvalidValue {
                    field: "fluid temperature after implicit advection",
                    index: i,
                    value: t_out[i],
                    reason: "must be finite",
                });
            }
            if acyclic || change <= tolerance {
                return Ok(sweeps);
            }
            if sweeps == max_sweeps {
                return Err(ThermoError::SolverNotConverged {
                    iterations: sweeps,
                    residual: change,
                    tolerance,
                });
            }
        }
    }
}
