//! The run summary: what `--json` prints on stdout and what the human report shows on stderr.

use serde::Serialize;

/// Summary of a run. Optional fields are omitted from the JSON when they do not apply (the peak
/// only exists for calibration scenes).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Scene title, if any.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub title: Option<String>,
    /// The stages composed from the scene, in order.
    pub stages: Vec<crate::simulation::StageKind>,
    /// Mechanical steps taken by the run (after preparation).
    pub steps: u64,
    /// Wall-clock time of the whole command (preparation included), s.
    pub wall_time_s: f64,
    /// Wall-clock time of the preparation alone, s.
    pub prepare_wall_time_s: f64,
    /// Simulated time of the run, s.
    pub sim_time_s: f64,
    /// DEM time step in use, s.
    pub dt_s: f64,
    /// DEM critical time step `sqrt(m_min/Kn_max)`, s.
    pub critical_dt_s: f64,
    /// Number of grains.
    pub grains: usize,
    /// Porosity measured at bonding (union of discs over the box); `null` for a disc loaded
    /// from a packing file, which has no box to measure it in.
    pub porosity: Option<f64>,
    /// Bonds created at preparation.
    pub bonds: usize,
    /// Bonds broken so far.
    pub broken_bonds: usize,
    /// With `walls.bottom_adhesion`: grain–bottom-wall bonds made, and how many have broken.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wall_bonds: Option<usize>,
    /// With `walls.bottom_adhesion`: grain–bottom-wall bonds broken so far.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub broken_wall_bonds: Option<usize>,
    /// Out-of-plane thickness `t = 2·R_max`, m.
    pub thickness_m: f64,
    /// Mean normal stress on the left/right walls at the end, Pa (compressive positive).
    pub stress_horizontal_pa: f64,
    /// Mean normal stress on the top/bottom walls at the end, Pa (compressive positive).
    pub stress_vertical_pa: f64,
    /// Unbalanced-force ratio at the end.
    pub unbalanced_force_ratio: f64,
    /// Why the run stopped.
    pub stop_reason: String,
    /// Calibration scenes: peak stress, Pa.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub peak_stress_pa: Option<f64>,
    /// Calibration scenes: nominal strain at the peak.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub strain_at_peak: Option<f64>,
    /// Calibration scenes: platen approach at the peak, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub displacement_at_peak_m: Option<f64>,
    /// Permeability tests: Darcy permeability `κ`, m² (Eq. 55).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub permeability_m2: Option<f64>,
    /// Permeability tests: the details (flow rate, imbalance, network size).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub permeability: Option<crate::permeability::PermeabilityResult>,
    /// Injection runs: the stages of the coupled step.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupled_stages: Option<Vec<crate::coupled::CoupledStage>>,
    /// Time of breakthrough, s (`null` if none).
    pub breakthrough_time_s: Option<f64>,
    /// Fracture length along the breakthrough chain / specimen height (`null` if none).
    pub l_rel: Option<f64>,
    /// The breakthrough path by the run's criterion, from the slot to the top: grain centres
    /// (`bonds`) or VP centroids (`hydraulic`) at detection, m (absent without breakthrough).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub breakthrough_path_xy: Option<Vec<[f64; 2]>>,
    /// Injection runs: the criterion behind `breakthrough_time_s` (`run.breakthrough`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub breakthrough_criterion: Option<crate::fracture::Criterion>,
    /// Spec §5's bond-chain breakthrough time, s (`null` if none; tracked whatever the
    /// criterion, but the run stops at the criterion's).
    pub bond_breakthrough_time_s: Option<f64>,
    /// The pore-space ("hydraulic") breakthrough time, s (`null` if none; tracked whatever
    /// the criterion).
    pub hydraulic_breakthrough_time_s: Option<f64>,
    /// Remeshes of the pore mesh.
    pub remeshes: u64,
    /// Injection runs: the remeshes by trigger (porenet's counters).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remesh_reasons: Option<porenet::RemeshCounters>,
    /// Injection runs: VP fluid volumes held at the density cap (`Coupled::volume_clamps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub volume_clamps: Option<u64>,
    /// Injection runs: VP pressures held at twice the injection pressure in the fluid forces
    /// (VP × step, `Coupled::pressure_caps`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pressure_caps: Option<u64>,
    /// Pore mass balance `|now − initial − injected| / max(initial, injected)` (`null` without
    /// a pore fluid).
    pub mass_balance_rel_error: Option<f64>,
    /// Injection runs: the mass bookkeeping, kg.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mass: Option<crate::coupled::MassBalance>,
    /// Energy balance `|E_now − E_0 − H_slot − Q_walls − ΔE_mesh| / max(|E_0|, |E_now|,
    /// |H_slot|)` of the heat stage (`null` without `physics.heat`); see
    /// [`crate::coupled_heat::EnergyBalance`].
    pub energy_balance_rel_error: Option<f64>,
    /// Heat runs: the energy bookkeeping, J.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub energy: Option<crate::coupled_heat::EnergyBalance>,
    /// Injection runs: wall time per stage of the coupled step in this process, s (after a
    /// resume: since the resume). Their sum is the coupled steps' share of `wall_time_s`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage_wall_time_s: Option<crate::stage_times::StageTimes>,
    /// Injection runs: what the flow solver did in this process (steps, halvings, EOS and PCG
    /// iterations; after a resume, since the resume).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flow_solver: Option<crate::flow_counters::FlowCounters>,
}

impl Summary {
    /// A few lines for a person, on stderr.
    pub fn human(&self) -> String {
        let mut s = String::new();
        if let Some(t) = &self.title {
            s.push_str(&format!("{t}\n"));
        }
        s.push_str(&format!(
            "  grains {}   porosity {}   bonds {}   broken {}\n",
            self.grains,
            self.porosity
                .map(|p| format!("{p:.4}"))
                .unwrap_or_else(|| "n/a".into()),
            self.bonds,
            self.broken_bonds
        ));
        if let (Some(n), Some(b)) = (self.wall_bonds, self.broken_wall_bonds) {
            s.push_str(&format!("  bottom-wall bonds {n}   broken {b}\n"));
        }
        s.push_str(&format!(
            "  wall stress: horizontal {:.3} MPa, vertical {:.3} MPa   unbalanced force ratio {:.2e}\n",
            self.stress_horizontal_pa / 1e6,
            self.stress_vertical_pa / 1e6,
            self.unbalanced_force_ratio
        ));
        s.push_str(&format!(
            "  {} steps of dt = {:.3e} s (critical {:.3e} s), simulated {:.4e} s\n",
            self.steps, self.dt_s, self.critical_dt_s, self.sim_time_s
        ));
        if let (Some(p), Some(e)) = (self.peak_stress_pa, self.strain_at_peak) {
            s.push_str(&format!(
                "  peak stress {:.3} MPa at strain {:.4} %\n",
                p / 1e6,
                e * 100.0
            ));
        }
        if let Some(p) = &self.permeability {
            s.push_str(&format!(
                "  permeability {:.4e} m^2 (Q = {:.4e} m^3/s, imbalance {:.1e}, {} of {} VPs connected)\n",
                p.permeability_m2, p.flow_rate_m3_s, p.imbalance, p.connected_vps, p.vps
            ));
        }
        if let Some(m) = &self.mass {
            s.push_str(&format!(
                "  pores: liquid {:.4e} kg, gas {:.4e} kg, injected {:.4e} kg, mass balance {:.1e}; remeshes {}\n",
                m.liquid_kg, m.gas_kg, m.injected_kg, m.rel_error, self.remeshes
            ));
            if let Some(e) = self.energy_balance_rel_error {
                s.push_str(&format!("  energy balance {e:.1e}\n"));
            }
            let by = self
                .breakthrough_criterion
                .map_or(String::new(), |c| format!(" ({c})"));
            match (self.breakthrough_time_s, self.l_rel) {
                (Some(t), Some(l)) => {
                    s.push_str(&format!("  breakthrough{by} at {t:.4e} s, l_rel {l:.3}\n"))
                }
                _ => s.push_str(&format!("  no breakthrough{by}\n")),
            }
        }
        s.push_str(&format!(
            "  stopped: {}   wall time {:.2} s (preparation {:.2} s)\n",
            self.stop_reason, self.wall_time_s, self.prepare_wall_time_s
        ));
        s
    }
}
