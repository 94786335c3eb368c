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
    // Branch-free sgn(F·v) ∈ {−1, 0, 1}: the sign is random across grains, so branches would
    // mispredict half the time. F·(1 − α·s) gives exactly F·(1 ∓ α) or F.
    let fv = force * velocity;
    let s = ((fv > 0.0) as i32 - (fv < 0.0) as i32) as f64;
    force * (1.0 - alpha * s)
}

#[cfg(test)]
mod tests {
    use super::cundall;

    /// The sign rule of Eq. 7, exactly (no tolerance: one multiplication each).
    #[test]
    fn damping_sign_rule() {
        let a = 0.08;
        // Force along the motion: reduced.
        assert_eq!(cundall(10.0, 1.0, a), 10.0 * (1.0 - a));
        assert_eq!(cundall(-10.0, -2.0, a), -10.0 * (1.0 - a));
        // Force against the motion: amplified (it brakes harder).
        assert_eq!(cundall(10.0, -1.0, a), 10.0 * (1.0 + a));
        assert_eq!(cundall(-10.0, 3.0, a), -10.0 * (1.0 + a));
        // At rest: untouched.
        assert_eq!(cundall(10.0, 0.0, a), 10.0);
        // |F_damped| never changes sign for α < 1.
        assert!(cundall(1.0, 1.0, 0.99) > 0.0);
    }
}
