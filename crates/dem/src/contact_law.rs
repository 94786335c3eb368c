//! The grain–grain contact law of paper Eqs. 1–6 (spec §1), evaluated per interacting pair.

use crate::bond::{BondFailure, BondStatus};

/// Per-pair state, cached constants and last results. Pairs are stored sorted by `(i, j)`,
/// `i < j`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub(crate) struct Interaction {
    pub i: u32,
    pub j: u32,
    pub status: BondStatus,
    /// Overlap at bonding \[m\]; 0 for pairs never bonded.
    pub u0: f64,
    /// Shear force along the current tangent `t = (−n_y, n_x)` \[N\]. Storing the component on
    /// the tangent that turns with the normal is, in 2D, exactly "rotating the previous shear
    /// force into the current tangent plane" (Eq. 2).
    pub fs: f64,
    /// Time of bond failure \[s\] (NaN while intact or never bonded).
    pub break_time: f64,
    /// Cached from the radii (refreshed when radii change): `Ra + Rb`, `Ra² − Rb²`,
    /// `Kn`, `Ks` (Eq. 3), `T·R²`, `C·R²` (Eq. 6).
    pub sum: f64,
    pub r2diff: f64,
    pub kn: f64,
    pub ks: f64,
    pub t_lim: f64,
    pub c_lim: f64,
    /// Squared centre distance beyond which the pair carries no force: `(Ra+Rb)²` unbonded,
    /// `(Ra+Rb−U0)²` broken (−1 if `U0 ≥ Ra+Rb`), ∞ while bonded. Refreshed with the constants
    /// and on breakage, so the kernel's early exit is one comparison.
    pub active_d2: f64,
}

impl Interaction {
    /// A fresh pair, never bonded; call [`Interaction::refresh`] before use.
    pub fn new(i: u32, j: u32) -> Self {
        Self {
            i,
            j,
            status: BondStatus::None,
            u0: 0.0,
            fs: 0.0,
            break_time: f64::NAN,
            sum: 0.0,
            r2diff: 0.0,
            kn: 0.0,
            ks: 0.0,
            t_lim: 0.0,
            c_lim: 0.0,
            active_d2: 0.0,
        }
    }

    /// Recomputes `active_d2` from the status, `U0` and `Ra + Rb`.
    #[inline]
    pub fn refresh_limit(&mut self) {
        self.active_d2 = match self.status {
            BondStatus::None => self.sum * self.sum,
            BondStatus::Broken(_) => {
                let l = self.sum - self.u0;
                if l > 0.0 {
                    l * l
                } else {
                    -1.0
                }
            }
            BondStatus::Intact => f64::INFINITY,
        };
    }

    /// Recomputes the cached constants from the radii and the material.
    #[inline]
    pub fn refresh(&mut self, radius: &[f64], m: &crate::material::Material) {
        let ri = radius[self.i as usize];
        let rj = radius[self.j as usize];
        self.sum = ri + rj;
        self.r2diff = ri * ri - rj * rj;
        self.kn = m.normal_stiffness(ri, rj);
        self.ks = m.shear_stiffness(ri, rj);
        self.t_lim = m.tensile_limit(ri, rj);
        self.c_lim = m.cohesive_limit(ri, rj);
        self.refresh_limit();
    }

    /// A record that must outlive the neighbour list (bonded once: `U0` is kept for life).
    #[inline]
    pub fn is_persistent(&self) -> bool {
        self.status != BondStatus::None
    }
}

/// Material constants the kernel needs beyond the per-pair cache.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactParams {
    pub tan_mu: f64,
    pub dt: f64,
    pub time: f64,
}

/// Packed kinematics of one grain, `[x, y, vx, vy, ω, R]`, so that a pair's evaluation touches
/// two cache lines instead of twelve arrays.
pub(crate) type Kin = [f64; 6];

/// The force a pair exerts: `[fx, fy]` on grain `i` (grain `j` gets the opposite) and the
/// moments `[m_i, m_j]` \[N, N·m\].
pub(crate) type PairForce = [f64; 4];

/// Evaluates one pair: Eqs. 1–6 with the spec §1 rules; updates its state and writes its force.
///
/// Positions are at step `n`, velocities at `n − 1/2` (leapfrog), so the shear increment
/// `ΔXs = v_rel,t·dt` is the tangential displacement over the last step at the contact point,
/// grain rotations included. The contact point lies on the radical line (the contact line of the
/// pore mesh), at distance `d_i = (d² + Ri² − Rj²)/(2d)` from centre `i`.
#[inline]
pub(crate) fn evaluate(c: &mut Interaction, out: &mut PairForce, kin: &[Kin], p: &ContactParams) {
    let a = &kin[c.i as usize];
    let b = &kin[c.j as usize];
    let dx = b[0] - a[0];
    let dy = b[1] - a[1];
    let d2 = dx * dx + dy * dy;
    // Unbonded: force only while the discs overlap (U > 0). Broken: compression only while
    // U > U0, otherwise force-free (the Coulomb cap then zeroes the shear).
    if d2 >= c.active_d2 {
        c.fs = 0.0;
        *out = [0.0; 4];
        return;
    }
    let sum = c.sum;
    let dist = d2.sqrt();
    let u = sum - dist;
    // Coincident centres have no direction; pick +x (never happens in a sane packing).
    let (nx, ny, di) = if dist > 0.0 {
        let inv = 1.0 / dist;
        // max/min, not clamp: clamp carries a min ≤ max assertion on the hot path.
        let di = (0.5 * (d2 + c.r2diff) * inv).max(0.0).min(dist);
        (dx * inv, dy * inv, di)
    } else {
        (1.0, 0.0, 0.0)
    };
    let dj = dist - di;
    let (tx, ty) = (-ny, nx);
    // Tangential relative velocity of j's contact point with respect to i's:
    // v_ci = v_i + ω_i·d_i·t, v_cj = v_j − ω_j·d_j·t.
    let vt = (b[2] - a[2]) * tx + (b[3] - a[3]) * ty - b[4] * dj - a[4] * di;
    let mut fs = c.fs + c.ks * vt * p.dt;
    let mut fn_ = c.kn * (u - c.u0);
    if c.status == BondStatus::Intact {
        if -fn_ > c.t_lim {
            c.status = BondStatus::Broken(BondFailure::Tension);
            c.break_time = p.time;
            c.refresh_limit();
        } else if fs.abs() > c.c_lim + fn_ * p.tan_mu {
            c.status = BondStatus::Broken(BondFailure::Shear);
            c.break_time = p.time;
            c.refresh_limit();
        }
    }
    if c.status != BondStatus::Intact {
        // Eq. 5 and spec §1: no tension, Coulomb cap on the shear force.
        fn_ = fn_.max(0.0);
        let cap = fn_ * p.tan_mu;
        if fs.abs() > cap {
            fs = cap.copysign(fs);
        }
    }
    c.fs = fs;
    // Force on i: compression pushes i along −n; shear drags i along +t. Moments about each
    // centre of the shear force at the contact point (n × t = 1).
    *out = [-fn_ * nx + fs * tx, -fn_ * ny + fs * ty, di * fs, dj * fs];
}
