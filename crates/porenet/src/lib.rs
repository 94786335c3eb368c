//! The virtual pore network (spec §2): the pore space between grains triangulated into virtual
//! pores (VPs) and solid cells, T2T and S2S channels, mesh motion, remeshing with exact
//! mass-conserving transfer, and fluid forces on grains.
//!
//! Entry points: [`build_mesh`], [`move_mesh`], [`needs_remesh`], [`remesh_and_transfer`],
//! [`fluid_forces`]. Inputs are plain data ([`MeshInput`], [`MeshParams`]); outputs are the
//! structure-of-arrays fields of [`Mesh`].

mod build;
mod clip;
mod contact;
mod error;
mod forces;
mod input;
mod mesh;
mod motion;
#[cfg(target_arch = "x86_64")]
mod motion_avx2;
mod motion_split;
pub mod packing;
mod pockets;
mod solid_region;
mod transfer;
mod virtual_work;
mod volume_rates;
mod wall_work;

pub use build::{build_mesh, exact_solid_areas};
pub use clip::{clip_triangles, polygon_area};
pub use contact::{detect_contacts, ContactList, NearPairs, Partner};
pub use error::MeshError;
pub use forces::{fluid_forces, s2s_mean_pressure, FluidForces, FluidLoads};
pub use input::{InjectionSlot, MeshInput, MeshParams, Wall, Walls};
pub use mesh::*;
pub use motion::{move_mesh, needs_remesh, update_solid_areas, RemeshReason};
pub use transfer::{
    remesh_and_transfer, transfer_fields, transfer_map, TransferMap, TransferReport,
};
pub use virtual_work::VirtualWork;
pub use volume_rates::{segment_volume_changes, Displacements};
