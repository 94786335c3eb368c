//! Cundall's non-viscous (local) damping, paper Eq. 7.

/// Damped force component `F·(1 − α_d·sgn(F·v))` (Eq. 7).
///
/// Applied to each force component with the matching velocity component, and to the moment with
/// the angular velocity. The force is reduced when it accelerates the grain (`F·v > 0`) and
/// amplified when it decelerates it (`F·v < 0`); `sgn(0) = 0` leaves it unchanged, so a grain at
/// rest feels its full force. The work removed per cycle is a fixed fraction of the oscillation
/// energy, independent of frequency — the point of this damping for quasi-static loading.
#[inline]
pub fn cundall(force: f64, velocity: f64, alpha: f64) -> f64 {
    // Eq. 7 as written, F − α·sgn(F·v)·F, using sgn(F·v)·F = |F|·sgn(v): branch-free (the sign
    // is random across grains, so a branch would mispredict half the time). v = 0 leaves F.
    let a = if velocity == 0.0 { 0.0 } else { alpha };
    force - (a * force.abs()).copysign(velocity)
}

#[cfg(test)]
mod tests {
    use super::cundall;

    /// The sign rule of Eq. 7, exactly (no tolerance: one multiplication each).
    #[test]
    fn damping_sign_rule() {
        let a = 0.08;
        // Force along the motion: reduced, F − α·F.
        assert_eq!(cundall(10.0, 1.0, a), 10.0 - a * 10.0);
        assert_eq!(cundall(-10.0, -2.0, a), -10.0 + a * 10.0);
        // Force against the motion: amplified (it brakes harder), F + α·F.
        assert_eq!(cundall(10.0, -1.0, a), 10.0 + a * 10.0);
        assert_eq!(cundall(-10.0, 3.0, a), -10.0 - a * 10.0);
        // No force: none.
        assert_eq!(cundall(0.0, 3.0, a), 0.0);
        // At rest: untouched.
        assert_eq!(cundall(10.0, 0.0, a), 10.0);
        // |F_damped| never changes sign for α < 1.
        assert!(cundall(1.0, 1.0, 0.99) > 0.0);
    }
}
