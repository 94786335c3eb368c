//! The grain–grain contact law of paper Eqs. 1–6 (spec §1), evaluated per interacting pair.

use crate::bond::{BondFailure, BondStatus};

/// Per-pair state and last results. Pairs are stored sorted by `(i, j)`, `i < j`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Interaction {
    pub i: u32,
    pub j: u32,
    /// Overlap at bonding \[m\]; 0 for pairs never bonded.
    pub u0: f64,
    /// Shear force along the current tangent `t = (−n_y, n_x)` \[N\]. Storing the component on
    /// the tangent that turns with the normal is, in 2D, exactly "rotating the previous shear
    /// force into the current tangent plane" (Eq. 2).
    pub fs: f64,
    /// Normal force, compression positive \[N\] (after the contact law: 0 when not loaded).
    pub fn_: f64,
    /// Overlap `U = Ra + Rb − distance` at the last evaluation \[m\].
    pub u: f64,
    pub status: BondStatus,
    /// Time of bond failure \[s\] (NaN while intact or never bonded).
    pub break_time: f64,
    /// Force on grain `i` \[N\] (grain `j` receives the opposite).
    pub fx: f64,
    pub fy: f64,
    /// Moments on `i` and `j` \[N·m\].
    pub mi: f64,
    pub mj: f64,
}

impl Interaction {
    /// A fresh pair, never bonded.
    pub fn new(i: u32, j: u32) -> Self {
        Self {
            i,
            j,
            u0: 0.0,
            fs: 0.0,
            fn_: 0.0,
            u: f64::NEG_INFINITY,
            status: BondStatus::None,
            break_time: f64::NAN,
            fx: 0.0,
            fy: 0.0,
            mi: 0.0,
            mj: 0.0,
        }
    }

    /// A record that must outlive the neighbour list (bonded once: `U0` kept for life).
    #[inline]
    pub fn is_persistent(&self) -> bool {
        self.status != BondStatus::None
    }

    #[inline]
    fn clear_output(&mut self) {
        self.fs = 0.0;
        self.fn_ = 0.0;
        self.fx = 0.0;
        self.fy = 0.0;
        self.mi = 0.0;
        self.mj = 0.0;
    }
}

/// Material constants the kernel needs, pre-computed once per step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactParams {
    pub ec: f64,
    pub nu: f64,
    pub tan_mu: f64,
    pub tensile: f64,
    pub cohesion: f64,
    pub dt: f64,
    pub time: f64,
}

/// Read-only kinematics of all grains.
#[derive(Clone, Copy)]
pub(crate) struct Kinematics<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub omega: &'a [f64],
    pub radius: &'a [f64],
}

/// Evaluates one pair: Eqs. 1–6 with the spec §1 rules, updates its state and writes the force
/// and moments it exerts.
///
/// Positions are at step `n`, velocities at `n − 1/2` (leapfrog), so the shear increment
/// `ΔXs = v_rel,t·dt` is the tangential displacement over the last step at the contact point,
/// grain rotations included. The contact point lies on the radical line (the contact line of the
/// pore mesh), at distance `d_i = (d² + Ri² − Rj²)/(2d)` from centre `i`.
#[inline]
pub(crate) fn evaluate(c: &mut Interaction, k: &Kinematics<'_>, p: &ContactParams) {
    let i = c.i as usize;
    let j = c.j as usize;
    let dx = k.x[j] - k.x[i];
    let dy = k.y[j] - k.y[i];
    let d2 = dx * dx + dy * dy;
    let ri = k.radius[i];
    let rj = k.radius[j];
    let sum = ri + rj;
    match c.status {
        BondStatus::None => {
            // Unbonded: the contact exists only while the discs overlap (U > 0).
            if d2 >= sum * sum {
                c.u = sum - d2.sqrt();
                c.clear_output();
                return;
            }
        }
        BondStatus::Broken(_) => {
            // Broken: compression only while U > U0; otherwise force-free (and Coulomb caps the
            // shear at 0). Cheap early exit for opened cracks.
            let lim = sum - c.u0;
            if lim <= 0.0 || d2 >= lim * lim {
                c.u = sum - d2.sqrt();
                c.clear_output();
                return;
            }
        }
        BondStatus::Intact => {}
    }
    let dist = d2.sqrt();
    let u = sum - dist;
    // Coincident centres have no direction; pick +x (never happens in a sane packing).
    let (nx, ny) = if dist > 0.0 {
        (dx / dist, dy / dist)
    } else {
        (1.0, 0.0)
    };
    let (tx, ty) = (-ny, nx);
    let kn = p.ec * 2.0 * ri * rj / sum;
    let ks = p.nu * kn;
    let (di, dj) = if dist > 0.0 {
        let di = ((d2 + ri * ri - rj * rj) / (2.0 * dist)).clamp(0.0, dist);
        (di, dist - di)
    } else {
        (0.0, 0.0)
    };
    // Tangential relative velocity of j's contact point with respect to i's:
    // v_ci = v_i + ω_i·d_i·t, v_cj = v_j − ω_j·d_j·t.
    let vt =
        (k.vx[j] - k.vx[i]) * tx + (k.vy[j] - k.vy[i]) * ty - k.omega[j] * dj - k.omega[i] * di;
    let mut fs = c.fs + ks * vt * p.dt;
    let mut fn_ = kn * (u - c.u0);
    if c.status == BondStatus::Intact {
        let r = ri.min(rj);
        let r2 = r * r;
        if -fn_ > p.tensile * r2 {
            c.status = BondStatus::Broken(BondFailure::Tension);
            c.break_time = p.time;
        } else if fs.abs() > p.cohesion * r2 + fn_ * p.tan_mu {
            c.status = BondStatus::Broken(BondFailure::Shear);
            c.break_time = p.time;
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
    c.u = u;
    c.fn_ = fn_;
    c.fs = fs;
    // Force on i: compression pushes i along −n; shear drags i along +t.
    c.fx = -fn_ * nx + fs * tx;
    c.fy = -fn_ * ny + fs * ty;
    // Moments about each centre of the shear force at the contact point (n × t = 1).
    c.mi = di * fs;
    c.mj = dj * fs;
}
