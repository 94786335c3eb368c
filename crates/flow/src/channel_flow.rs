//! Channel flow: single-phase plane Poiseuille (Eq. 10) and the stratified two-layer solution
//! (Eqs. 11–15, closed form of spec §3.1) with its wall shear stresses.
//!
//! Geometry: a slit of aperture h between two plates, depth t (out of plane), length L; the
//! liquid layer of height `h_q = α_q·h` lies on one wall, the gas layer `h_p = α_p·h` on the
//! other. `G = (P_a − P_b)/L` drives the flow from a to b (positive G, positive flow).

/// Result of the two-layer solution for one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoLayerFlow {
    /// Liquid volumetric flow Q_q [m³/s], positive from a to b.
    pub q_liquid: f64,
    /// Gas volumetric flow Q_p [m³/s].
    pub q_gas: f64,
    /// Interface velocity u_i \[m/s\].
    pub u_interface: f64,
    /// Shear stress on the wall wetted by the liquid \[Pa\], in the flow direction.
    pub tau_wall_liquid: f64,
    /// Shear stress on the wall wetted by the gas \[Pa\], in the flow direction.
    pub tau_wall_gas: f64,
}

/// Per-unit `(ΔP·t/L)` layer conductances `(c_q, c_p)` [m³/(Pa·s)·m/m²]: `Q_k = c_k·ΔP·t/L`.
///
/// From spec §3.1 with `u_i = G·h·h_q·h_p / (2·(μ_q·h_p + μ_p·h_q))` (the closed form with the
/// fractions multiplied out, so a vanishing layer gives no division by zero):
/// `c_q = h_q³/(12μ_q) + h·h_q²·h_p/(4(μ_q h_p + μ_p h_q))`, and symmetrically for the gas.
#[inline]
pub fn layer_conductances(h: f64, alpha_q: f64, alpha_p: f64, mu_q: f64, mu_p: f64) -> (f64, f64) {
    let hq = alpha_q * h;
    let hp = alpha_p * h;
    if hp == 0.0 {
        return (hq * hq * hq / (12.0 * mu_q), 0.0);
    }
    if hq == 0.0 {
        return (0.0, hp * hp * hp / (12.0 * mu_p));
    }
    let s = h * hq * hp / (4.0 * (mu_q * hp + mu_p * hq));
    (
        hq * hq * hq / (12.0 * mu_q) + s * hq,
        hp * hp * hp / (12.0 * mu_p) + s * hp,
    )
}

/// Single-phase volumetric flow [m³/s], Eq. 10 times the depth: `Q = h³/(12μ)·(P_a − P_b)/L·t`.
#[inline]
pub fn poiseuille_flow(h: f64, length: f64, thickness: f64, mu: f64, dp: f64) -> f64 {
    h * h * h / (12.0 * mu) * dp / length * thickness
}

/// The full two-layer solution: flows, interface velocity and wall shear stresses.
///
/// Velocity profiles (y from each wall into the channel): `u_k(y) = G/(2μ_k)·y(h_k − y) +
/// u_i·y/h_k`; wall stress `τ_k = μ_k·u_k'(0) = G·h_k/2 + μ_k·u_i/h_k`. Force balance:
/// `τ_q + τ_p = G·h`. A vanishing layer takes the single-phase value `G·h/2` on its wall.
pub fn two_layer(
    h: f64,
    length: f64,
    thickness: f64,
    alpha_q: f64,
    alpha_p: f64,
    mu_q: f64,
    mu_p: f64,
    dp: f64,
) -> TwoLayerFlow {
    let g = dp / length;
    let hq = alpha_q * h;
    let hp = alpha_p * h;
    let (cq, cp) = layer_conductances(h, alpha_q, alpha_p, mu_q, mu_p);
    let (u_i, tq, tp) = if hq == 0.0 || hp == 0.0 {
        (0.0, 0.5 * g * h, 0.5 * g * h)
    } else {
        let u = g * h * hq * hp / (2.0 * (mu_q * hp + mu_p * hq));
        (
            u,
            0.5 * g * hq + mu_q * u / hq,
            0.5 * g * hp + mu_p * u / hp,
        )
    };
    TwoLayerFlow {
        q_liquid: cq * g * thickness,
        q_gas: cp * g * thickness,
        u_interface: u_i,
        tau_wall_liquid: tq,
        tau_wall_gas: tp,
    }
}

/// Reynolds number of one layer, `Re = ρ·ū·D_h/μ` with the slit hydraulic diameter `D_h = 2h_k`
/// and `ū = Q_k/(h_k·t)`, i.e. `Re = 2·|ρ·Q_k|/(μ·t)` [-]; `mass_flow = ρ·Q_k` \[kg/s\].
#[inline]
pub fn reynolds(mass_flow: f64, mu: f64, thickness: f64) -> f64 {
    2.0 * mass_flow.abs() / (mu * thickness)
}
