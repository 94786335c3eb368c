//! Discrete element mechanics of bonded circular grains (spec §1, paper Eqs. 1–7).
//!
//! Owns particles, contacts, cohesive bonds and their failure, rigid walls (fixed, moving or
//! servo-controlled), Cundall damping, leapfrog integration and specimen preparation.
//!
//! Entry points: [`World`] (state and [`World::step`]), [`prepare`] / [`confine`] (specimen
//! preparation), [`Packing`] (CSV import/export), [`Material`] (Table 1 micro-parameters).

mod bond;
mod contact;
mod contact_law;
mod damping;
mod error;
mod geometry;
mod integrator;
mod material;
mod neighbour;
mod packing_io;
mod pair_forces;
mod particles;
pub mod porosity;
mod preparation;
mod wall_bond;
mod walls;
mod world;

pub use bond::{Bond, BondFailure};
pub use contact::{Contact, ContactPartner};
pub use damping::cundall;
pub use error::DemError;
pub use material::Material;
pub use packing_io::{PackedBond, Packing, WallSeat};
pub use particles::Particles;
pub use preparation::{
    confine, prepare, Confinement, ConfinementReport, PreparationReport, SpecimenShape,
    SpecimenSpec,
};
pub use wall_bond::{WallAdhesion, WallBond};
pub use walls::{ServoParams, Wall, WallControl, WallSide};
pub use world::{World, TIME_STEP_SAFETY};
