//! Finite-volume heat transfer (spec §4, paper Eqs. 30–50): advection and diffusion in the pore
//! fluid, conduction in and between grains, and fluid–solid exchange.
