//! The heat state: energy (the conserved variable) and temperature per cell, the VP masses the
//! heat capacities come from, and the energy ledger.

use serde::{Deserialize, Serialize};

use crate::capacity::{fluid_capacity, solid_capacity, temperature_from_energy};
use crate::error::{CellId, ThermoError};
use crate::graph::{check_positive, ThermalGraph};
use crate::properties::PropertyHooks;

/// Cumulative energy that crossed the system boundary \[J\], so that
/// `E_now − initial − reservoir − boundary − adjustment` is the balance error (round-off only).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct EnergyLedger {
    /// Total energy when the ledger was opened \[J\].
    pub initial: f64,
    /// Net enthalpy brought in by reservoir links (inflow at the reservoir temperature, outflow at
    /// the VP temperature) \[J\].
    pub reservoir: f64,
    /// Net heat conducted in through Dirichlet faces \[J\].
    pub boundary: f64,
    /// Energy changed outside the step by the coupling (mass re-synchronisation, remesh transfer
    /// round-off), recorded so the balance stays checkable \[J\].
    pub adjustment: f64,
}

/// Per-cell heat state. Invariant: `energy = C(T)·(T − T_ref)` for every cell, with the VP heat
/// capacity from `liquid_mass`/`gas_mass` (mass-weighted).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThermalState {
    /// Simulated time \[s\].
    pub time: f64,
    /// VP temperature \[K\].
    pub fluid_temperature: Vec<f64>,
    /// VP energy `E = (m_q c_p,q + m_p c_p,p)(T − T_ref)` \[J\].
    pub fluid_energy: Vec<f64>,
    /// VP liquid mass \[kg\]; advanced by the step with the flow's fluxes.
    pub liquid_mass: Vec<f64>,
    /// VP gas mass \[kg\].
    pub gas_mass: Vec<f64>,
    /// Solid cell temperature \[K\].
    pub solid_temperature: Vec<f64>,
    /// Solid cell energy `E = V ρ_s c_p,s (T − T_ref)` \[J\].
    pub solid_energy: Vec<f64>,
    /// Energy ledger.
    pub ledger: EnergyLedger,
}

fn check_len(field: &'static str, got: usize, expected: usize) -> Result<(), ThermoError> {
    if got == expected {
        Ok(())
    } else {
        Err(ThermoError::LengthMismatch {
            field,
            expected,
            got,
        })
    }
}

impl ThermalState {
    /// A state from temperatures \[K\] and VP phase masses \[kg\]; opens the ledger at its energy.
    pub fn new<P: PropertyHooks + ?Sized>(
        graph: &ThermalGraph,
        props: &P,
        liquid_mass: Vec<f64>,
        gas_mass: Vec<f64>,
        fluid_temperature: Vec<f64>,
        solid_temperature: Vec<f64>,
    ) -> Result<Self, ThermoError> {
        graph.validate()?;
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        check_len("liquid_mass", liquid_mass.len(), nf)?;
        check_len("gas_mass", gas_mass.len(), nf)?;
        check_len("fluid_temperature", fluid_temperature.len(), nf)?;
        check_len("solid_temperature", solid_temperature.len(), ns)?;
        check_positive("liquid_mass", &liquid_mass, true)?;
        check_positive("gas_mass", &gas_mass, true)?;
        check_positive("fluid_temperature", &fluid_temperature, false)?;
        check_positive("solid_temperature", &solid_temperature, false)?;
        let tr = graph.t_ref;
        let fluid_energy = (0..nf)
            .map(|i| {
                let t = fluid_temperature[i];
                fluid_capacity(graph, props, liquid_mass[i], gas_mass[i], t) * (t - tr)
            })
            .collect();
        let solid_energy = (0..ns)
            .map(|j| {
                let t = solid_temperature[j];
                solid_capacity(graph, props, j, t) * (t - tr)
            })
            .collect();
        let mut s = Self {
            time: 0.0,
            fluid_temperature,
            fluid_energy,
            liquid_mass,
            gas_mass,
            solid_temperature,
            solid_energy,
            ledger: EnergyLedger::default(),
        };
        s.ledger.initial = s.total_energy();
        Ok(s)
    }

    /// Uniform fluid and solid temperatures \[K\].
    pub fn uniform<P: PropertyHooks + ?Sized>(
        graph: &ThermalGraph,
        props: &P,
        liquid_mass: Vec<f64>,
        gas_mass: Vec<f64>,
        t_fluid: f64,
        t_solid: f64,
    ) -> Result<Self, ThermoError> {
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        Self::new(
            graph,
            props,
            liquid_mass,
            gas_mass,
            vec![t_fluid; nf],
            vec![t_solid; ns],
        )
    }

    /// A state from energies \[J\] and masses \[kg\], e.g. after a remesh transfer moved the energies
    /// and masses to a new graph; temperatures are recovered from `E = C(T)·(T − T_ref)`.
    /// `ledger` is carried over from the old state.
    pub fn from_energies<P: PropertyHooks + ?Sized>(
        graph: &ThermalGraph,
        props: &P,
        liquid_mass: Vec<f64>,
        gas_mass: Vec<f64>,
        fluid_energy: Vec<f64>,
        solid_energy: Vec<f64>,
        time: f64,
        ledger: EnergyLedger,
    ) -> Result<Self, ThermoError> {
        graph.validate()?;
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        check_len("liquid_mass", liquid_mass.len(), nf)?;
        check_len("gas_mass", gas_mass.len(), nf)?;
        check_len("fluid_energy", fluid_energy.len(), nf)?;
        check_len("solid_energy", solid_energy.len(), ns)?;
        check_positive("liquid_mass", &liquid_mass, true)?;
        check_positive("gas_mass", &gas_mass, true)?;
        let tr = graph.t_ref;
        let constant = props.is_constant();
        let mut fluid_temperature = vec![tr; nf];
        for i in 0..nf {
            let (mq, mp) = (liquid_mass[i], gas_mass[i]);
            fluid_temperature[i] = temperature_from_energy(
                CellId::Fluid(i),
                fluid_energy[i],
                tr,
                tr,
                constant,
                |t| fluid_capacity(graph, props, mq, mp, t),
            )?;
        }
        let mut solid_temperature = vec![tr; ns];
        for j in 0..ns {
            solid_temperature[j] = temperature_from_energy(
                CellId::Solid(j),
                solid_energy[j],
                tr,
                tr,
                constant,
                |t| solid_capacity(graph, props, j, t),
            )?;
        }
        Ok(Self {
            time,
            fluid_temperature,
            fluid_energy,
            liquid_mass,
            gas_mass,
            solid_temperature,
            solid_energy,
            ledger,
        })
    }

    /// Replace the VP masses by the flow solver's (e.g. after it clamped a near-empty VP), keeping
    /// the temperatures; the energy change goes to `ledger.adjustment`. Returns that change \[J\].
    pub fn sync_masses<P: PropertyHooks + ?Sized>(
        &mut self,
        graph: &ThermalGraph,
        props: &P,
        liquid_mass: &[f64],
        gas_mass: &[f64],
    ) -> Result<f64, ThermoError> {
        let nf = graph.n_fluid;
        check_len("liquid_mass", liquid_mass.len(), nf)?;
        check_len("gas_mass", gas_mass.len(), nf)?;
        check_len("state.fluid_energy", self.fluid_energy.len(), nf)?;
        check_positive("liquid_mass", liquid_mass, true)?;
        check_positive("gas_mass", gas_mass, true)?;
        let tr = graph.t_ref;
        let mut delta = 0.0;
        for i in 0..nf {
            let t = self.fluid_temperature[i];
            let e = fluid_capacity(graph, props, liquid_mass[i], gas_mass[i], t) * (t - tr);
            delta += e - self.fluid_energy[i];
            self.fluid_energy[i] = e;
        }
        self.liquid_mass.copy_from_slice(liquid_mass);
        self.gas_mass.copy_from_slice(gas_mass);
        self.ledger.adjustment += delta;
        Ok(delta)
    }

    /// Σ VP energy \[J\], summed in index order.
    pub fn fluid_energy_total(&self) -> f64 {
        self.fluid_energy.iter().sum()
    }

    /// Σ solid energy \[J\], summed in index order.
    pub fn solid_energy_total(&self) -> f64 {
        self.solid_energy.iter().sum()
    }

    /// Total energy \[J\].
    pub fn total_energy(&self) -> f64 {
        self.fluid_energy_total() + self.solid_energy_total()
    }

    /// `E_now − E_0 − Σ inflows` \[J\]: zero up to round-off for a correct step.
    pub fn energy_balance_error(&self) -> f64 {
        let l = &self.ledger;
        self.total_energy() - l.initial - l.reservoir - l.boundary - l.adjustment
    }

    /// Total liquid and gas mass in the VPs \[kg\].
    pub fn total_mass(&self) -> (f64, f64) {
        (self.liquid_mass.iter().sum(), self.gas_mass.iter().sum())
    }

    pub(crate) fn check_shape(&self, graph: &ThermalGraph) -> Result<(), ThermoError> {
        let nf = graph.n_fluid;
        let ns = graph.n_solid();
        check_len("state.fluid_temperature", self.fluid_temperature.len(), nf)?;
        check_len("state.fluid_energy", self.fluid_energy.len(), nf)?;
        check_len("state.liquid_mass", self.liquid_mass.len(), nf)?;
        check_len("state.gas_mass", self.gas_mass.len(), nf)?;
        check_len("state.solid_temperature", self.solid_temperature.len(), ns)?;
        check_len("state.solid_energy", self.solid_energy.len(), ns)
    }
}
