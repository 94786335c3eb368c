//! Leapfrog (central-difference) integration of one degree of freedom, with Cundall damping.

use crate::damping::cundall;

/// Advances one degree of freedom by one step of the leapfrog scheme:
/// `v^{n+1/2} = v^{n−1/2} + dt·F_d/m`, `q^{n+1} = q^n + dt·v^{n+1/2}`, where `F_d` is the force
/// (or moment) after Cundall damping (Eq. 7) against the current velocity `v^{n−1/2}`.
///
/// Second-order accurate and symplectic for `alpha = 0`; stable for `dt < 2/ω_max`.
#[inline]
pub(crate) fn advance(q: &mut f64, v: &mut f64, force: f64, inv_mass: f64, alpha: f64, dt: f64) {
    let f = cundall(force, *v, alpha);
    *v += f * inv_mass * dt;
    *q += *v * dt;
}

#[cfg(test)]
mod tests {
    use super::advance;

    /// An undamped harmonic oscillator: leapfrog keeps the modified energy
    /// `½k x_n² + ½m v_{n−½} v_{n+½}` exactly (to round-off, 1e-12 relative over 10⁴ steps),
    /// the discrete invariant of the scheme, which tests that the update order is right.
    #[test]
    fn leapfrog_invariant_of_harmonic_oscillator() {
        let (m, k, dt) = (2.0, 50.0, 0.01);
        let (mut x, mut v) = (1.0, 0.0);
        let e0 = {
            let v_next = v - dt * k * x / m;
            0.5 * k * x * x + 0.5 * m * v * v_next
        };
        for _ in 0..10_000 {
            let v_prev = v;
            let f = -k * x;
            let x_n = x;
            advance(&mut x, &mut v, f, 1.0 / m, 0.0, dt);
            let e = 0.5 * k * x_n * x_n + 0.5 * m * v_prev * v;
            assert!((e - e0).abs() < 1e-12 * e0, "e = {e}, e0 = {e0}");
        }
    }
}
