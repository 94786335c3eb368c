//! The virtual pore network (spec §2): the pore space between grains triangulated into virtual
//! pores (VPs) and solid cells, T2T and S2S channels, mesh motion, remeshing with exact
//! mass-conserving transfer, and fluid forces on grains.
