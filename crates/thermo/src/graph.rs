//! The finite-volume graph heat lives on: fluid cells (virtual pores), solid cells owned by grains,
//! and the faces between them. Plain structure-of-arrays data, filled by the coupling crate from
//! the pore network's triangle and channel arrays; no dependency on any other crate.
//!
//! Geometry is given in 2D (areas in m², lengths in m) plus the out-of-plane thickness `t`
//! (spec: `t = 2·R_max`): a cell volume is `area·t`, a face area `length·t`.

use serde::{Deserialize, Serialize};

use crate::error::ThermoError;
use crate::properties::FluidMaterial;

/// Kind of a fluid–fluid channel; both carry advection and diffusion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ChannelKind {
    /// Real channel between two VPs sharing a triangle edge: width = edge length `e`.
    T2T,
    /// Virtual channel along a contact line (Eq. 40): width = aperture `h`, length = contact-line
    /// length.
    S2S,
}

/// Fluid–fluid channels (T2T and S2S), in the order the flow solver indexes its channel fluxes.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Channels {
    /// First VP of each channel; a positive mass flux goes from `a` to `b`.
    pub a: Vec<u32>,
    /// Second VP of each channel.
    pub b: Vec<u32>,
    /// Cross-section width \[m\]: `e` (T2T) or `h` (S2S); the face area is `width·t`.
    pub width: Vec<f64>,
    /// Conduction length \[m\]: centroid distance `L` (T2T) or contact-line length (S2S).
    pub length: Vec<f64>,
    /// T2T or S2S (diagnostics only: both use `G = λ_face·width·t / length`).
    pub kind: Vec<ChannelKind>,
}

/// Solid cells (triangles of grains).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SolidCells {
    /// Triangle area \[m²\] (volume = area·t).
    pub area: Vec<f64>,
    /// Volumetric heat capacity `ρ_s·c_p,s` [J/(m³·K)] at the reference state.
    pub rho_cp: Vec<f64>,
    /// Conductivity `λ_s` [W/(m·K)] at the reference state.
    pub conductivity: Vec<f64>,
    /// Owning grain (0-based, `< n_grains`).
    pub grain: Vec<u32>,
}

/// Kind of a solid–solid face.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum SolidFaceKind {
    /// Shared edge of two cells of the same grain.
    Internal,
    /// Contact line between cells of two different grains (bonded or not: perfect thermal contact).
    Contact,
}

/// Solid–solid faces. Conductance: two half-cell resistances in series,
/// `G = length·t / (dist_a/λ_a + dist_b/λ_b)`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SolidFaces {
    /// First solid cell.
    pub a: Vec<u32>,
    /// Second solid cell.
    pub b: Vec<u32>,
    /// Face length \[m\] (edge or contact-line length).
    pub length: Vec<f64>,
    /// Distance from the centroid of `a` to the face line \[m\].
    pub dist_a: Vec<f64>,
    /// Distance from the centroid of `b` to the face line \[m\].
    pub dist_b: Vec<f64>,
    /// Internal or contact.
    pub kind: Vec<SolidFaceKind>,
}

/// Fluid–solid exchange faces: grain boundary segments shared by a solid cell and a VP.
/// Conductance `G = length·t / (dist_solid/λ_s + dist_fluid/λ_eff)`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ExchangeFaces {
    /// Solid cell.
    pub solid: Vec<u32>,
    /// Virtual pore.
    pub fluid: Vec<u32>,
    /// Segment length \[m\].
    pub length: Vec<f64>,
    /// Distance from the solid cell's centroid to the segment \[m\].
    pub dist_solid: Vec<f64>,
    /// Distance from the VP's centroid to the segment \[m\].
    pub dist_fluid: Vec<f64>,
}

/// Reservoir links: a VP fed by (or draining into) a fixed-state reservoir (the injection slot).
/// The mass fluxes per link come with each step; inflow carries the reservoir temperature.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct ReservoirLinks {
    /// The VP the reservoir touches.
    pub vp: Vec<u32>,
    /// Reservoir temperature \[K\] (the injection temperature).
    pub temperature: Vec<f64>,
}

/// Which cell list an index refers to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CellSide {
    /// A virtual pore.
    Fluid,
    /// A solid cell.
    Solid,
}

/// Fixed-temperature (Dirichlet) boundary faces; walls are adiabatic unless listed here.
/// Conductance `G = length·t·λ_cell / dist`; the heat crossing them goes to the ledger.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct DirichletFaces {
    /// Fluid or solid cell.
    pub side: Vec<CellSide>,
    /// Cell index within its side.
    pub cell: Vec<u32>,
    /// Face length \[m\].
    pub length: Vec<f64>,
    /// Distance from the cell centroid to the face \[m\].
    pub dist: Vec<f64>,
    /// Boundary temperature \[K\].
    pub temperature: Vec<f64>,
}

/// The whole thermal graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThermalGraph {
    /// Out-of-plane thickness `t` \[m\].
    pub thickness: f64,
    /// Reference temperature of the energy `E = C·(T − T_ref)` \[K\] (Eqs. 31, 50).
    pub t_ref: f64,
    /// Number of fluid cells (VPs).
    pub n_fluid: usize,
    /// Number of grains (solid cells name their grain).
    pub n_grains: usize,
    /// Liquid and gas base properties.
    pub fluid_material: FluidMaterial,
    /// Solid cells.
    pub solid: SolidCells,
    /// Fluid–fluid channels.
    pub channels: Channels,
    /// Solid–solid faces.
    pub solid_faces: SolidFaces,
    /// Fluid–solid faces.
    pub exchange: ExchangeFaces,
    /// Reservoir links.
    pub reservoirs: ReservoirLinks,
    /// Fixed-temperature boundary faces.
    pub dirichlet: DirichletFaces,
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

fn check_index(field: &'static str, v: &[u32], bound: usize) -> Result<(), ThermoError> {
    // Fast pass (vectorisable max), diagnostic pass only on failure.
    let max = v.iter().copied().max().unwrap_or(0) as usize;
    if v.is_empty() || max < bound {
        return Ok(());
    }
    let index = v.iter().position(|&x| x as usize >= bound).unwrap_or(0);
    Err(ThermoError::IndexOutOfRange {
        field,
        index,
        value: v[index] as usize,
        bound,
    })
}

/// `x > 0` and finite for every entry (`allow_zero` relaxes to `x ≥ 0`).
pub(crate) fn check_positive(
    field: &'static str,
    v: &[f64],
    allow_zero: bool,
) -> Result<(), ThermoError> {
    let ok = |x: f64| x.is_finite() && (x > 0.0 || (allow_zero && x == 0.0));
    // Branch-free fold first: the common case is all good.
    if v.iter().fold(true, |acc, &x| acc & ok(x)) {
        return Ok(());
    }
    let index = v.iter().position(|&x| !ok(x)).unwrap_or(0);
    Err(ThermoError::InvalidValue {
        field,
        index,
        value: v[index],
        reason: if allow_zero {
            "must be finite and >= 0"
        } else {
            "must be finite and > 0"
        },
    })
}

impl ThermalGraph {
    /// An empty graph (no cells) with the given thickness, reference temperature and fluid.
    pub fn empty(thickness: f64, t_ref: f64, fluid_material: FluidMaterial) -> Self {
        Self {
            thickness,
            t_ref,
            n_fluid: 0,
            n_grains: 0,
            fluid_material,
            solid: SolidCells::default(),
            channels: Channels::default(),
            solid_faces: SolidFaces::default(),
            exchange: ExchangeFaces::default(),
            reservoirs: ReservoirLinks::default(),
            dirichlet: DirichletFaces::default(),
        }
    }

    /// Number of solid cells.
    pub fn n_solid(&self) -> usize {
        self.solid.area.len()
    }

    /// Number of fluid–fluid channels.
    pub fn n_channels(&self) -> usize {
        self.channels.a.len()
    }

    /// Check every length, index and value; the step functions call this first, so a graph that
    /// passes can never make them panic or divide by zero.
    pub fn validate(&self) -> Result<(), ThermoError> {
        check_positive("thickness", &[self.thickness], false)?;
        check_positive("t_ref", &[self.t_ref], true)?;
        self.fluid_material.validate()?;
        let nf = self.n_fluid;
        let ns = self.n_solid();

        let s = &self.solid;
        check_len("solid.rho_cp", s.rho_cp.len(), ns)?;
        check_len("solid.conductivity", s.conductivity.len(), ns)?;
        check_len("solid.grain", s.grain.len(), ns)?;
        check_positive("solid.area", &s.area, false)?;
        check_positive("solid.rho_cp", &s.rho_cp, false)?;
        check_positive("solid.conductivity", &s.conductivity, false)?;
        check_index("solid.grain", &s.grain, self.n_grains)?;
        let mut owned = vec![false; self.n_grains];
        for &g in &s.grain {
            owned[g as usize] = true;
        }
        if let Some(grain) = owned.iter().position(|&o| !o) {
            return Err(ThermoError::EmptyGrain {
                grain,
                n_grains: self.n_grains,
            });
        }

        let c = &self.channels;
        let nc = c.a.len();
        check_len("channels.b", c.b.len(), nc)?;
        check_len("channels.width", c.width.len(), nc)?;
        check_len("channels.length", c.length.len(), nc)?;
        check_len("channels.kind", c.kind.len(), nc)?;
        check_index("channels.a", &c.a, nf)?;
        check_index("channels.b", &c.b, nf)?;
        check_positive("channels.width", &c.width, true)?;
        check_positive("channels.length", &c.length, false)?;
        if let Some(k) = (0..nc).find(|&k| c.a[k] == c.b[k]) {
            return Err(ThermoError::Topology {
                field: "channels",
                index: k,
                reason: format!("joins VP {} to itself", c.a[k]),
            });
        }

        let f = &self.solid_faces;
        let nsf = f.a.len();
        check_len("solid_faces.b", f.b.len(), nsf)?;
        check_len("solid_faces.length", f.length.len(), nsf)?;
        check_len("solid_faces.dist_a", f.dist_a.len(), nsf)?;
        check_len("solid_faces.dist_b", f.dist_b.len(), nsf)?;
        check_len("solid_faces.kind", f.kind.len(), nsf)?;
        check_index("solid_faces.a", &f.a, ns)?;
        check_index("solid_faces.b", &f.b, ns)?;
        check_positive("solid_faces.length", &f.length, true)?;
        check_positive("solid_faces.dist_a", &f.dist_a, true)?;
        check_positive("solid_faces.dist_b", &f.dist_b, true)?;
        for k in 0..nsf {
            let (a, b) = (f.a[k] as usize, f.b[k] as usize);
            let same = s.grain[a] == s.grain[b];
            let reason = if a == b {
                Some(format!("joins solid cell {a} to itself"))
            } else if f.dist_a[k] + f.dist_b[k] <= 0.0 {
                Some("dist_a + dist_b must be > 0".to_string())
            } else if same && f.kind[k] == SolidFaceKind::Contact {
                Some(format!("contact face inside grain {}", s.grain[a]))
            } else if !same && f.kind[k] == SolidFaceKind::Internal {
                Some(format!(
                    "internal face between grains {} and {}",
                    s.grain[a], s.grain[b]
                ))
            } else {
                None
            };
            if let Some(reason) = reason {
                return Err(ThermoError::Topology {
                    field: "solid_faces",
                    index: k,
                    reason,
                });
            }
        }

        let e = &self.exchange;
        let ne = e.solid.len();
        check_len("exchange.fluid", e.fluid.len(), ne)?;
        check_len("exchange.length", e.length.len(), ne)?;
        check_len("exchange.dist_solid", e.dist_solid.len(), ne)?;
        check_len("exchange.dist_fluid", e.dist_fluid.len(), ne)?;
        check_index("exchange.solid", &e.solid, ns)?;
        check_index("exchange.fluid", &e.fluid, nf)?;
        check_positive("exchange.length", &e.length, true)?;
        check_positive("exchange.dist_solid", &e.dist_solid, true)?;
        check_positive("exchange.dist_fluid", &e.dist_fluid, true)?;
        if let Some(k) = (0..ne).find(|&k| e.dist_solid[k] + e.dist_fluid[k] <= 0.0) {
            return Err(ThermoError::Topology {
                field: "exchange",
                index: k,
                reason: "dist_solid + dist_fluid must be > 0".to_string(),
            });
        }

        let r = &self.reservoirs;
        check_len("reservoirs.temperature", r.temperature.len(), r.vp.len())?;
        check_index("reservoirs.vp", &r.vp, nf)?;
        check_positive("reservoirs.temperature", &r.temperature, false)?;

        let d = &self.dirichlet;
        let nd = d.cell.len();
        check_len("dirichlet.side", d.side.len(), nd)?;
        check_len("dirichlet.length", d.length.len(), nd)?;
        check_len("dirichlet.dist", d.dist.len(), nd)?;
        check_len("dirichlet.temperature", d.temperature.len(), nd)?;
        check_positive("dirichlet.length", &d.length, true)?;
        check_positive("dirichlet.dist", &d.dist, false)?;
        check_positive("dirichlet.temperature", &d.temperature, false)?;
        for k in 0..nd {
            let bound = match d.side[k] {
                CellSide::Fluid => nf,
                CellSide::Solid => ns,
            };
            if d.cell[k] as usize >= bound {
                return Err(ThermoError::IndexOutOfRange {
                    field: "dirichlet.cell",
                    index: k,
                    value: d.cell[k] as usize,
                    bound,
                });
            }
        }
        Ok(())
    }
}
