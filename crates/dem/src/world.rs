//! The DEM world: grains, interacting pairs, walls, and the time step that ties them together.

use rayon::prelude::*;

use crate::contact_law::{evaluate, ContactParams, Interaction, Kin, PairForce, Separations};
use crate::error::{finite, positive, DemError};
use crate::integrator::advance;
use crate::material::Material;
use crate::neighbour::candidate_pairs;
use crate::pair_forces::PairAdjacency;
use crate::particles::Particles;
use crate::walls::{ServoParams, Wall, WallSide};

/// Safety factor on [`World::critical_time_step`] for the default time step.
///
/// `sqrt(m_min/Kn_max)` is the period scale of the stiffest, lightest contact. A grain with `z`
/// contacts (normal plus shear springs, `Ks = 0.35·Kn`) has, by Gershgorin's bound on the
/// stiffness matrix, `ω_max² ≤ 2·z·(1 + νc)·Kn/m`; leapfrog needs `dt < 2/ω_max`, i.e.
/// `dt < 0.43·sqrt(m/Kn)` for `z = 8` (dense 5 %-porosity packings have `z ≈ 6–7`). 0.2 leaves
/// a factor two on that bound.
pub const TIME_STEP_SAFETY: f64 = 0.2;

/// Items per parallel task (pairs or grains): large enough that rayon's per-task overhead stays
/// small on one thread, small enough to balance ~1000-grain specimens on two. Each task is a
/// plain sequential loop, which the compiler optimises like serial code.
const CHUNK: usize = 256;

/// Pairs per block of the pair loop's distance pass (see `Separations`): small enough that
/// one block's square roots and divisions fit in the out-of-order window beside the contact
/// law of the previous block.
const SEP_BLOCK: usize = 16;

/// The complete mechanical state and its stepping.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct World {
    pub(crate) particles: Particles,
    pub(crate) material: Material,
    pub(crate) dt: f64,
    pub(crate) time: f64,
    pub(crate) steps: u64,
    pub(crate) pairs: Vec<Interaction>,
    /// Force of each pair in the last step, parallel to `pairs`: `[fx, fy]` on grain `i`
    /// (grain `j` gets the opposite), moments `[m_i, m_j]`.
    pub(crate) pair_force: Vec<PairForce>,
    /// Packed `[x, y, vx, vy, ω, R]` per grain, written by the integrator, read by the pairs.
    pub(crate) kin: Vec<Kin>,
    /// Radii changed since the pair constants were cached.
    pub(crate) radii_changed: bool,
    /// `[1/m, 1/I]` per grain, cached with the pair constants (divisions off the hot path).
    pub(crate) inv_mass: Vec<[f64; 2]>,
    /// Per grain, its pairs in ascending pair order (the gather's fixed summation order).
    pub(crate) adjacency: PairAdjacency,
    pub(crate) walls: Vec<Wall>,
    pub(crate) servo: ServoParams,
    /// Factor on the grain–wall stiffness `Ec·2R` (1 except during preparation).
    pub(crate) wall_stiffness_factor: f64,
    pub(crate) ext_fx: Vec<f64>,
    pub(crate) ext_fy: Vec<f64>,
    pub(crate) ext_m: Vec<f64>,
    pub(crate) wall_fx: Vec<f64>,
    pub(crate) wall_fy: Vec<f64>,
    pub(crate) net_fx: Vec<f64>,
    pub(crate) net_fy: Vec<f64>,
    pub(crate) net_m: Vec<f64>,
    pub(crate) ref_x: Vec<f64>,
    pub(crate) ref_y: Vec<f64>,
    /// Largest squared displacement since the last rebuild, from the last integration \[m²\].
    pub(crate) max_disp2: f64,
    /// Largest radius growth since the last rebuild \[m\].
    pub(crate) growth: f64,
    pub(crate) margin: f64,
    pub(crate) thickness: f64,
    pub(crate) rebuilds: u64,
    pub(crate) needs_rebuild: bool,
}

impl World {
    /// A world of `particles` with `material`, bounded by `walls` (at most one per side; any
    /// subset, e.g. only top and bottom platens). No bonds yet: see [`World::bond_overlapping`].
    ///
    /// The time step is set to [`World::stable_time_step`]; the Verlet margin to `0.1·d_min`;
    /// the out-of-plane thickness to `t = 2·R_max`.
    pub fn new(
        particles: Particles,
        material: Material,
        walls: Vec<Wall>,
    ) -> Result<Self, DemError> {
        material.validate()?;
        if particles.is_empty() {
            return Err(DemError::NotPositive {
                field: "number of grains".into(),
                value: 0.0,
            });
        }
        let n = particles.len();
        let mut walls = walls;
        walls.sort_by_key(|w| w.side);
        for k in 1..walls.len() {
            if walls[k].side == walls[k - 1].side {
                return Err(DemError::Walls(format!(
                    "two {} walls given",
                    walls[k].side.name()
                )));
            }
        }
        for w in &walls {
            finite(&format!("walls.{}.position", w.side.name()), w.position)?;
        }
        let find = |s: WallSide| walls.iter().find(|w| w.side == s).map(|w| w.position);
        if let (Some(l), Some(r)) = (find(WallSide::Left), find(WallSide::Right)) {
            if l >= r {
                return Err(DemError::Walls(format!(
                    "left wall at {l} m is not left of the right wall at {r} m"
                )));
            }
        }
        if let (Some(b), Some(t)) = (find(WallSide::Bottom), find(WallSide::Top)) {
            if b >= t {
                return Err(DemError::Walls(format!(
                    "bottom wall at {b} m is not below the top wall at {t} m"
                )));
            }
        }
        for w in &mut walls {
            w.reset_seats(n);
        }
        let thickness = 2.0 * particles.max_radius();
        let margin = 0.2 * particles.min_radius();
        let mut world = Self {
            particles,
            material,
            dt: 0.0,
            time: 0.0,
            steps: 0,
            pairs: Vec::new(),
            pair_force: Vec::new(),
            kin: Vec::new(),
            radii_changed: false,
            inv_mass: Vec::new(),
            adjacency: PairAdjacency::default(),
            walls,
            servo: ServoParams::default(),
            wall_stiffness_factor: 1.0,
            ext_fx: vec![0.0; n],
            ext_fy: vec![0.0; n],
            ext_m: vec![0.0; n],
            wall_fx: vec![0.0; n],
            wall_fy: vec![0.0; n],
            net_fx: vec![0.0; n],
            net_fy: vec![0.0; n],
            net_m: vec![0.0; n],
            ref_x: Vec::new(),
            ref_y: Vec::new(),
            growth: 0.0,
            max_disp2: 0.0,
            margin,
            thickness,
            rebuilds: 0,
            needs_rebuild: true,
        };
        world.dt = world.stable_time_step();
        world.rebuild();
        Ok(world)
    }

    // ----- time stepping -------------------------------------------------------------------

    /// Advances the world by one time step (forces at `t`, leapfrog update to `t + dt`).
    ///
    /// 1. rebuild the neighbour list if a grain moved or grew by more than half the margin;
    /// 2. contact forces of all pairs, in parallel, each pair writing only its own record;
    /// 3. grain–wall forces (sequential, few grains);
    /// 4. per grain, in parallel: gather its pair forces in a fixed order, add wall and external
    ///    loads, damp (Eq. 7) and integrate;
    /// 5. move the walls (prescribed velocity or servo).
    ///
    /// Nothing is summed across threads, so the result is bit-identical for any thread count.
    pub fn step(&mut self) -> Result<(), DemError> {
        self.check_rebuild()?;
        let dt = self.dt;
        if self.radii_changed {
            self.refresh_pairs();
        }
        let params = ContactParams {
            tan_mu: self.material.tan_friction(),
            dt,
            time: self.time,
        };
        {
            // A plain slice, taken once: through the `Vec` the compiler reloads pointer and
            // length after every store.
            let kin: &[Kin] = &self.kin;
            self.pairs
                .par_chunks_mut(CHUNK)
                .zip(self.pair_force.par_chunks_mut(CHUNK))
                .for_each(|(pairs, forces)| {
                    // Blocks of `SEP_BLOCK` pairs; the next block's distances (square roots
                    // and divisions, see `Separations`) are computed before the current block
                    // is evaluated, so the divider overlaps the contact law.
                    let n = pairs.len();
                    let mut bufs = [Separations::<SEP_BLOCK>::new(), Separations::new()];
                    bufs[0].fill(pairs, kin);
                    for (b, start) in (0..n).step_by(SEP_BLOCK).enumerate() {
                        let end = (start + SEP_BLOCK).min(n);
                        // Alternate the two buffers (no copy): current and next block.
                        let [b0, b1] = &mut bufs;
                        let (cur, next) = if b % 2 == 0 { (b0, b1) } else { (b1, b0) };
                        next.fill(&pairs[end..], kin);
                        let block = pairs[start..end].iter_mut().zip(&mut forces[start..end]);
                        for ((c, f), sep) in block.zip(cur.iter()) {
                            evaluate(c, f, kin, &params, sep);
                        }
                    }
                });
        }
        self.wall_forces();
        self.max_disp2 = self.integrate();
        self.move_walls();
        self.time += dt;
        self.steps += 1;
        Ok(())
    }

    /// Runs `n` steps; stops at the first error.
    pub fn run(&mut self, n: u64) -> Result<(), DemError> {
        for _ in 0..n {
            self.step()?;
        }
        Ok(())
    }

    /// Gathers forces, damps and integrates every grain; returns the largest squared
    /// displacement since the last rebuild (NaN/∞ propagate as ∞: a blow-up).
    fn integrate(&mut self) -> f64 {
        let dt = self.dt;
        let alpha = self.material.damping;
        let adj = &self.adjacency;
        let forces: &[PairForce] = &self.pair_force;
        let (wfx, wfy) = (&self.wall_fx, &self.wall_fy);
        let (efx, efy, em) = (&self.ext_fx, &self.ext_fy, &self.ext_m);
        let (rx, ry) = (&self.ref_x, &self.ref_y);
        let p = &mut self.particles;
        let (inv_mass, radius) = (&self.inv_mass, &p.radius);
        (
            p.x.par_chunks_mut(CHUNK),
            p.y.par_chunks_mut(CHUNK),
            p.theta.par_chunks_mut(CHUNK),
            p.vx.par_chunks_mut(CHUNK),
            p.vy.par_chunks_mut(CHUNK),
            p.omega.par_chunks_mut(CHUNK),
            self.net_fx.par_chunks_mut(CHUNK),
            self.net_fy.par_chunks_mut(CHUNK),
            self.net_m.par_chunks_mut(CHUNK),
            self.kin.par_chunks_mut(CHUNK),
        )
            .into_par_iter()
            .enumerate()
            .map(|(ch, (x, y, th, vx, vy, om, nfx, nfy, nm, kin))| {
                let base = ch * CHUNK;
                let len = x.len();
                // Local copies: captured by reference they are reloaded after every store.
                let (alpha, dt) = (alpha, dt);
                // Re-slice everything to this chunk so the compiler drops the bounds checks.
                let (y, th, vx, vy, om) = (
                    &mut y[..len],
                    &mut th[..len],
                    &mut vx[..len],
                    &mut vy[..len],
                    &mut om[..len],
                );
                let (nfx, nfy, nm, kin) = (
                    &mut nfx[..len],
                    &mut nfy[..len],
                    &mut nm[..len],
                    &mut kin[..len],
                );
                let r = base..base + len;
                let (wfx, wfy, efx, efy, em) = (
                    &wfx[r.clone()],
                    &wfy[r.clone()],
                    &efx[r.clone()],
                    &efy[r.clone()],
                    &em[r.clone()],
                );
                let (inv_mass, radius) = (&inv_mass[r.clone()], &radius[r.clone()]);
                let (rx, ry) = (&rx[r.clone()], &ry[r.clone()]);
                let first = &adj.first[base..=base + len];
                let second_start = &adj.second_start[base..=base + len];
                let mut d2max = 0.0f64;
                let mut nan_probe = 0.0f64;
                for k in 0..len {
                    let (mut fx, mut fy, mut m) = (0.0, 0.0, 0.0);
                    // The grain's pair forces in ascending pair order (the fixed summation
                    // order): first the pairs where it is the second grain (the opposite
                    // force, its moment `m_j`), then the contiguous run where it is the first.
                    let second = second_start[k] as usize..second_start[k + 1] as usize;
                    for &p in &adj.second[second] {
                        let f = &forces[p as usize];
                        fx -= f[0];
                        fy -= f[1];
                        m += f[3];
                    }
                    for f in &forces[first[k] as usize..first[k + 1] as usize] {
                        fx += f[0];
                        fy += f[1];
                        m += f[2];
                    }
                    fx += wfx[k] + efx[k];
                    fy += wfy[k] + efy[k];
                    m += em[k];
                    nfx[k] = fx;
                    nfy[k] = fy;
                    nm[k] = m;
                    let [inv_m, inv_i] = inv_mass[k];
                    // Integrate in registers and store once: through `&mut x[k]` the compiler
                    // reloads every value after each store.
                    let (mut xk, mut yk, mut thk) = (x[k], y[k], th[k]);
                    let (mut vxk, mut vyk, mut omk) = (vx[k], vy[k], om[k]);
                    advance(&mut xk, &mut vxk, fx, inv_m, alpha, dt);
                    advance(&mut yk, &mut vyk, fy, inv_m, alpha, dt);
                    advance(&mut thk, &mut omk, m, inv_i, alpha, dt);
                    (x[k], y[k], th[k]) = (xk, yk, thk);
                    (vx[k], vy[k], om[k]) = (vxk, vyk, omk);
                    kin[k] = [xk, yk, vxk, vyk, omk, radius[k]];
                    let (dx, dy) = (xk - rx[k], yk - ry[k]);
                    let d2 = dx * dx + dy * dy;
                    // A plain comparison (one `maxsd`): `f64::max`'s NaN handling is not
                    // needed, the NaN probe below catches a blow-up.
                    if d2 > d2max {
                        d2max = d2;
                    }
                    // max() drops NaN; a sum keeps it, so a blow-up is still reported.
                    nan_probe += d2;
                }
                if nan_probe.is_nan() {
                    d2max = f64::INFINITY;
                }
                d2max
            })
            // max is exact, associative and commutative: the reduction order cannot matter.
            .reduce(|| 0.0, f64::max)
    }

    // ----- neighbour list --------------------------------------------------------------------

    fn check_rebuild(&mut self) -> Result<(), DemError> {
        if self.needs_rebuild {
            self.rebuild();
            return Ok(());
        }
        if !self.max_disp2.is_finite() {
            let p = &self.particles;
            let particle = (0..p.len())
                .find(|&i| !(p.x[i].is_finite() && p.y[i].is_finite()))
                .unwrap_or(0);
            return Err(DemError::NonFinite {
                particle,
                step: self.steps,
                dt: self.dt,
                dt_crit: self.critical_time_step(),
            });
        }
        let wall_drift = self
            .walls
            .iter()
            .map(|w| (w.position - w.ref_position).abs())
            .fold(0.0, f64::max);
        if self.max_disp2.sqrt() + self.growth + wall_drift > 0.5 * self.margin {
            self.rebuild();
        }
        Ok(())
    }

    /// Refreshes the pair constants and packed radii after a radius change.
    fn refresh_pairs(&mut self) {
        let p = &self.particles;
        for c in &mut self.pairs {
            c.refresh(&p.radius, &self.material);
        }
        for (k, r) in self.kin.iter_mut().zip(&p.radius) {
            k[5] = *r;
        }
        self.inv_mass = inverse_masses(p);
        self.radii_changed = false;
    }

    /// Rebuilds candidate pairs (keeping every bonded record), the per-grain adjacency and the
    /// wall candidate lists.
    pub(crate) fn rebuild(&mut self) {
        let p = &self.particles;
        let n = p.len();
        let cand = candidate_pairs(&p.x, &p.y, &p.radius, self.margin);
        // Merge: both lists are sorted by (i, j). Old records keep their state; bonded records
        // persist even when their grains are far apart (U0 is kept for life).
        let old = std::mem::take(&mut self.pairs);
        let mut merged = Vec::with_capacity(cand.len() + old.len() / 8);
        let (mut a, mut b) = (0, 0);
        while a < old.len() || b < cand.len() {
            let ka = old.get(a).map(|c| (c.i, c.j));
            let kb = cand.get(b).copied();
            match (ka, kb) {
                (Some(x), Some(y)) if x == y => {
                    merged.push(old[a]);
                    a += 1;
                    b += 1;
                }
                (Some(x), Some(y)) if x < y => {
                    if old[a].is_persistent() {
                        merged.push(old[a]);
                    }
                    a += 1;
                }
                (Some(_), None) => {
                    if old[a].is_persistent() {
                        merged.push(old[a]);
                    }
                    a += 1;
                }
                (_, Some(y)) => {
                    merged.push(Interaction::new(y.0, y.1));
                    b += 1;
                }
                (None, None) => unreachable!(),
            }
        }
        self.pairs = merged;
        for c in &mut self.pairs {
            c.refresh(&p.radius, &self.material);
        }
        self.radii_changed = false;
        self.inv_mass = inverse_masses(p);
        self.kin = (0..n)
            .map(|i| [p.x[i], p.y[i], p.vx[i], p.vy[i], p.omega[i], p.radius[i]])
            .collect();
        self.adjacency = PairAdjacency::new(&self.pairs, n);
        self.pair_force = vec![[0.0; 4]; self.pairs.len()];
        // Wall candidates: grains whose gap to the wall is below the margin.
        self.wall_fx.iter_mut().for_each(|f| *f = 0.0);
        self.wall_fy.iter_mut().for_each(|f| *f = 0.0);
        for w in &mut self.walls {
            w.candidates.clear();
            for i in 0..n {
                // A grain bonded to the wall stays a candidate however far it is pulled.
                if w.side.distance(w.position, p.x[i], p.y[i]) - p.radius[i] < self.margin
                    || w.bonded[i]
                {
                    w.candidates.push(i as u32);
                }
            }
            w.contact_force = vec![0.0; w.candidates.len()];
            w.contact_overlap = vec![f64::NEG_INFINITY; w.candidates.len()];
            w.ref_position = w.position;
        }
        self.ref_x = p.x.clone();
        self.ref_y = p.y.clone();
        self.growth = 0.0;
        self.max_disp2 = 0.0;
        self.rebuilds += 1;
        self.needs_rebuild = false;
    }

    // ----- time step ---------------------------------------------------------------------------

    /// `sqrt(m_min / Kn_max)` \[s\]: the lightest grain against the stiffest possible contact
    /// (the two largest grains, `Kn = Ec·R_max`, or a wall, `Ec·2R_max`).
    pub fn critical_time_step(&self) -> f64 {
        let p = &self.particles;
        let m_min = p.mass.iter().copied().fold(f64::INFINITY, f64::min);
        let rmax = p.max_radius();
        let mut kn_max = self.material.normal_stiffness(rmax, rmax);
        if !self.walls.is_empty() {
            kn_max = kn_max.max(self.wall_stiffness_factor * self.material.wall_stiffness(rmax));
        }
        (m_min / kn_max).sqrt()
    }

    /// [`TIME_STEP_SAFETY`] × [`World::critical_time_step`] \[s\].
    pub fn stable_time_step(&self) -> f64 {
        TIME_STEP_SAFETY * self.critical_time_step()
    }

    /// The time step in use \[s\].
    pub fn time_step(&self) -> f64 {
        self.dt
    }

    /// Sets the time step \[s\]; refuses a non-positive one or one above the critical step
    /// (`sqrt(m_min/Kn_max)`, beyond which leapfrog is certainly unstable for dense packings).
    pub fn set_time_step(&mut self, dt: f64) -> Result<(), DemError> {
        positive("dt", dt)?;
        let crit = self.critical_time_step();
        if dt > crit {
            return Err(DemError::OutOfRange {
                field: "dt".into(),
                value: dt,
                range: format!("(0, {crit:e}] s (critical time step)"),
                hint: format!("; {:e} s is the recommended step", self.stable_time_step()),
            });
        }
        self.dt = dt;
        Ok(())
    }

    /// Simulated time \[s\].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Neighbour-list rebuilds so far.
    pub fn rebuilds(&self) -> u64 {
        self.rebuilds
    }

    // ----- configuration ---------------------------------------------------------------------

    /// The grains (read-only SoA arrays).
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// Mutable access to the grains (e.g. to set velocities); forces a neighbour rebuild.
    /// Change radii with [`World::set_radii`], which keeps mass and inertia consistent.
    pub fn particles_mut(&mut self) -> &mut Particles {
        self.needs_rebuild = true;
        &mut self.particles
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.particles.len()
    }

    /// True if there are no grains (never, for a constructed world).
    pub fn is_empty(&self) -> bool {
        self.particles.is_empty()
    }

    /// The material.
    pub fn material(&self) -> &Material {
        &self.material
    }

    /// Replaces the material (validated). Stiffness follows on the next step.
    pub fn set_material(&mut self, material: Material) -> Result<(), DemError> {
        material.validate()?;
        self.material = material;
        self.radii_changed = true;
        Ok(())
    }

    /// Verlet margin of the neighbour list \[m\].
    pub fn verlet_margin(&self) -> f64 {
        self.margin
    }

    /// Sets the Verlet margin \[m\] (> 0): larger means fewer rebuilds but more candidate pairs.
    pub fn set_verlet_margin(&mut self, margin: f64) -> Result<(), DemError> {
        positive("verlet_margin", margin)?;
        self.margin = margin;
        self.needs_rebuild = true;
        Ok(())
    }

    /// Servo tuning.
    pub fn servo_params(&self) -> ServoParams {
        self.servo
    }

    /// Sets the servo tuning (`gain` in (0, 1], `max_speed` > 0).
    pub fn set_servo_params(&mut self, servo: ServoParams) -> Result<(), DemError> {
        positive("servo.gain", servo.gain)?;
        if servo.gain > 1.0 {
            return Err(DemError::OutOfRange {
                field: "servo.gain".into(),
                value: servo.gain,
                range: "(0, 1]".into(),
                hint: String::new(),
            });
        }
        positive("servo.max_speed", servo.max_speed)?;
        self.servo = servo;
        Ok(())
    }

    /// Out-of-plane thickness `t = 2·R_max` \[m\] (fixed at construction), used for stresses.
    pub fn thickness(&self) -> f64 {
        self.thickness
    }

    /// Sets the out-of-plane thickness \[m\].
    pub fn set_thickness(&mut self, t: f64) -> Result<(), DemError> {
        positive("thickness", t)?;
        self.thickness = t;
        Ok(())
    }

    // ----- coupling interface ----------------------------------------------------------------

    /// Sets the external force \[N\] and moment \[N·m\] on every grain (e.g. fluid pressure and
    /// shear). They act in every following step until set again.
    pub fn set_external_loads(
        &mut self,
        fx: &[f64],
        fy: &[f64],
        moment: &[f64],
    ) -> Result<(), DemError> {
        let n = self.len();
        for (name, a) in [("fx", fx), ("fy", fy), ("moment", moment)] {
            if a.len() != n {
                return Err(DemError::LengthMismatch {
                    field: format!("external {name}"),
                    got: a.len(),
                    expected: n,
                });
            }
            if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                return Err(DemError::NotFinite {
                    field: format!("external {name}[{k}]"),
                    value: a[k],
                });
            }
        }
        self.ext_fx.copy_from_slice(fx);
        self.ext_fy.copy_from_slice(fy);
        self.ext_m.copy_from_slice(moment);
        Ok(())
    }

    /// Removes all external loads.
    pub fn clear_external_loads(&mut self) {
        self.ext_fx.iter_mut().for_each(|v| *v = 0.0);
        self.ext_fy.iter_mut().for_each(|v| *v = 0.0);
        self.ext_m.iter_mut().for_each(|v| *v = 0.0);
    }

    /// External loads in effect: `(fx, fy, moment)`.
    pub fn external_loads(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.ext_fx, &self.ext_fy, &self.ext_m)
    }

    /// Sets all radii \[m\] (thermal expansion, `R = R0·(1 + α·ΔT)`); mass, inertia and the
    /// stiffness of every contact (Eq. 3) follow. `U0` of existing pairs is unchanged.
    pub fn set_radii(&mut self, radii: &[f64]) -> Result<(), DemError> {
        let n = self.len();
        if radii.len() != n {
            return Err(DemError::LengthMismatch {
                field: "radii".into(),
                got: radii.len(),
                expected: n,
            });
        }
        // Format the field name only on error: this runs every step under thermal expansion.
        if let Some(i) = radii.iter().position(|r| !(r.is_finite() && *r > 0.0)) {
            positive(&format!("radii[{i}]"), radii[i])?;
        }
        if radii == self.particles.radius.as_slice() {
            return Ok(()); // unchanged: keep the cached pair constants
        }
        let mut growth = self.growth;
        for (i, &r) in radii.iter().enumerate() {
            growth = growth.max(r - self.particles.radius[i] + self.growth);
            self.particles.set_radius(i, r, &self.material);
        }
        self.growth = growth;
        self.radii_changed = true;
        Ok(())
    }

    /// `set_radii` without validation, for preparation's growth loop (radii are positive there).
    pub(crate) fn set_radii_unchecked(&mut self, radii: &[f64]) {
        let mut growth = self.growth;
        for (i, &r) in radii.iter().enumerate() {
            growth = growth.max(r - self.particles.radius[i] + self.growth);
            self.particles.set_radius(i, r, &self.material);
        }
        self.growth = growth;
        self.radii_changed = true;
    }

    /// Net force on each grain in the last step, before damping: `(fx, fy, moment)`.
    pub fn net_forces(&self) -> (&[f64], &[f64], &[f64]) {
        (&self.net_fx, &self.net_fy, &self.net_m)
    }

    /// Number of candidate pairs in the neighbour list (a cost measure).
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    // ----- diagnostics ---------------------------------------------------------------------

    /// Kinetic energy, translational plus rotational, at the half-step velocities \[J\].
    pub fn kinetic_energy(&self) -> f64 {
        self.particles.kinetic_energy()
    }

    /// Unbalanced-force ratio: mean net force on a grain over mean contact force magnitude
    /// (YADE's `unbalancedForce`), from the last step. 0 at static equilibrium; 0 if there is
    /// no force at all.
    pub fn unbalanced_force_ratio(&self) -> f64 {
        let n = self.len();
        let mut net = 0.0;
        for i in 0..n {
            net += (self.net_fx[i] * self.net_fx[i] + self.net_fy[i] * self.net_fy[i]).sqrt();
        }
        let (mut sum, mut count) = (0.0, 0usize);
        // |F| of each pair from its force vector (|F|² = Fn² + Fs², n ⟂ t).
        for f in &self.pair_force {
            if f[0] != 0.0 || f[1] != 0.0 {
                sum += (f[0] * f[0] + f[1] * f[1]).sqrt();
                count += 1;
            }
        }
        for w in &self.walls {
            for &f in &w.contact_force {
                if f > 0.0 {
                    sum += f;
                    count += 1;
                }
            }
        }
        if count == 0 || sum == 0.0 {
            return if net == 0.0 { 0.0 } else { f64::INFINITY };
        }
        (net / n as f64) / (sum / count as f64)
    }

    /// Keeps only grains with `keep[i]` (e.g. those inside a disc); their pairs, bonds and wall
    /// seats are renumbered; pairs with a removed grain are dropped.
    pub fn retain_particles(&mut self, keep: &[bool]) -> Result<(), DemError> {
        let n = self.len();
        if keep.len() != n {
            return Err(DemError::LengthMismatch {
                field: "keep".into(),
                got: keep.len(),
                expected: n,
            });
        }
        if !keep.iter().any(|&k| k) {
            return Err(DemError::NotPositive {
                field: "number of grains kept".into(),
                value: 0.0,
            });
        }
        let map = self.particles.retain(keep);
        let pairs = std::mem::take(&mut self.pairs);
        self.pairs = pairs
            .into_iter()
            .filter_map(|mut c| {
                let i = map[c.i as usize]?;
                let j = map[c.j as usize]?;
                c.i = i as u32;
                c.j = j as u32;
                Some(c)
            })
            .collect();
        fn keep_kept<T>(v: &mut Vec<T>, keep: &[bool]) {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        }
        let filt = |v: &mut Vec<f64>| keep_kept(v, keep);
        for w in &mut self.walls {
            filt(&mut w.u0);
            filt(&mut w.bond_break_time);
            keep_kept(&mut w.bonded, keep);
        }
        for v in [
            &mut self.ext_fx,
            &mut self.ext_fy,
            &mut self.ext_m,
            &mut self.wall_fx,
            &mut self.wall_fy,
            &mut self.net_fx,
            &mut self.net_fy,
            &mut self.net_m,
        ] {
            filt(v);
        }
        self.rebuild();
        Ok(())
    }

    /// Resets time and step counters to zero (after preparation).
    pub fn reset_clock(&mut self) {
        self.time = 0.0;
        self.steps = 0;
    }
}

fn inverse_masses(p: &Particles) -> Vec<[f64; 2]> {
    p.mass
        .iter()
        .zip(&p.inertia)
        .map(|(m, i)| [1.0 / m, 1.0 / i])
        .collect()
}
