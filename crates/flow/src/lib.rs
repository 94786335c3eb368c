//! Two-phase (liquid + gas) flow through the virtual pore network (spec §3, paper Eqs. 10–29):
//! Peng–Robinson fluids with the Péneloux shift, the phase split of Eq. 29, two-layer channel
//! fluxes, explicit sub-cycled and implicit virtual-pore updates.
