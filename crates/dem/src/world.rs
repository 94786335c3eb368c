//! The DEM world: grains, interacting pairs, walls, and the time step that ties them together.

use rayon::prelude::*;

use crate::bond::{Bond, BondStatus};
use crate::contact::{Contact, ContactPartner};
use crate::contact_law::{evaluate, ContactParams, Interaction, Kin, PairForce};
use crate::error::{finite, positive, DemError};
use crate::geometry::{circle_chord, wall_chord};
use crate::integrator::advance;
use crate::material::Material;
use crate::neighbour::candidate_pairs;
use crate::particles::Particles;
use crate::walls::{ServoParams, Wall, WallControl, WallSide};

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

/// The complete mechanical state and its stepping.
#[derive(Debug, Clone)]
pub struct World {
    pub(crate) particles: Particles,
    pub(crate) material: Material,
    dt: f64,
    time: f64,
    steps: u64,
    pub(crate) pairs: Vec<Interaction>,
    /// Force of each pair in the last step, parallel to `pairs`.
    pair_force: Vec<PairForce>,
    /// Packed `[x, y, vx, vy, ω, R]` per grain, written by the integrator, read by the pairs.
    kin: Vec<Kin>,
    /// Radii changed since the pair constants were cached.
    radii_changed: bool,
    /// Pairs `row_start[i]..row_start[i+1]` have grain `i` as their first member (pairs are
    /// sorted by `(i, j)`).
    row_start: Vec<u32>,
    /// Per grain, the pairs where it is the second member, ascending: `col[col_start[j]..]`.
    col_start: Vec<u32>,
    col: Vec<u32>,
    pub(crate) walls: Vec<Wall>,
    servo: ServoParams,
    /// Factor on the grain–wall stiffness `Ec·2R` (1 except during preparation).
    pub(crate) wall_stiffness_factor: f64,
    ext_fx: Vec<f64>,
    ext_fy: Vec<f64>,
    ext_m: Vec<f64>,
    wall_fx: Vec<f64>,
    wall_fy: Vec<f64>,
    net_fx: Vec<f64>,
    net_fy: Vec<f64>,
    net_m: Vec<f64>,
    ref_x: Vec<f64>,
    ref_y: Vec<f64>,
    /// Largest squared displacement since the last rebuild, from the last integration \[m²\].
    max_disp2: f64,
    /// Largest radius growth since the last rebuild \[m\].
    growth: f64,
    margin: f64,
    thickness: f64,
    rebuilds: u64,
    needs_rebuild: bool,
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
            w.u0 = vec![0.0; n];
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
            row_start: vec![0; n + 1],
            col_start: vec![0; n + 1],
            col: Vec::new(),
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
            let kin = &self.kin;
            self.pairs
                .par_chunks_mut(CHUNK)
                .zip(self.pair_force.par_chunks_mut(CHUNK))
                .for_each(|(pairs, forces)| {
                    for (c, f) in pairs.iter_mut().zip(forces.iter_mut()) {
                        evaluate(c, f, kin, &params);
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

    fn wall_forces(&mut self) {
        let p = &self.particles;
        for w in &self.walls {
            for &c in &w.candidates {
                self.wall_fx[c as usize] = 0.0;
                self.wall_fy[c as usize] = 0.0;
            }
        }
        let kfac = self.wall_stiffness_factor * self.material.contact_modulus * 2.0;
        for w in &mut self.walls {
            let [nx, ny] = w.side.inward_normal();
            let (mut f_tot, mut k_tot) = (0.0, 0.0);
            for (k, &c) in w.candidates.iter().enumerate() {
                let i = c as usize;
                let r = p.radius[i];
                let u = r - w.side.distance(w.position, p.x[i], p.y[i]);
                let u0 = w.u0[i];
                let mut f = 0.0;
                if u > 0.0 && u > u0 {
                    let kn = kfac * r;
                    f = kn * (u - u0);
                    f_tot += f;
                    k_tot += kn;
                    self.wall_fx[i] += f * nx;
                    self.wall_fy[i] += f * ny;
                }
                w.contact_force[k] = f;
                w.contact_overlap[k] = u;
            }
            w.force = f_tot;
            w.stiffness = k_tot;
        }
    }

    /// Gathers forces, damps and integrates every grain; returns the largest squared
    /// displacement since the last rebuild (NaN/∞ propagate as ∞: a blow-up).
    fn integrate(&mut self) -> f64 {
        let dt = self.dt;
        let alpha = self.material.damping;
        let pf = &self.pair_force;
        let (row_start, col_start, col) = (&self.row_start, &self.col_start, &self.col);
        let (wfx, wfy) = (&self.wall_fx, &self.wall_fy);
        let (efx, efy, em) = (&self.ext_fx, &self.ext_fy, &self.ext_m);
        let (rx, ry) = (&self.ref_x, &self.ref_y);
        let p = &mut self.particles;
        let (mass, inertia, radius) = (&p.mass, &p.inertia, &p.radius);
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
                let (mass, inertia, radius) =
                    (&mass[r.clone()], &inertia[r.clone()], &radius[r.clone()]);
                let (rx, ry) = (&rx[r.clone()], &ry[r.clone()]);
                let rows = &row_start[base..=base + len];
                let cols = &col_start[base..=base + len];
                let mut d2max = 0.0f64;
                for k in 0..len {
                    // Fixed order: pairs where the grain comes first, then where it is second.
                    let (mut fx, mut fy, mut m) = (0.0, 0.0, 0.0);
                    for f in &pf[rows[k] as usize..rows[k + 1] as usize] {
                        fx += f[0];
                        fy += f[1];
                        m += f[2];
                    }
                    for &e in &col[cols[k] as usize..cols[k + 1] as usize] {
                        let f = &pf[e as usize];
                        fx -= f[0];
                        fy -= f[1];
                        m += f[3];
                    }
                    fx += wfx[k] + efx[k];
                    fy += wfy[k] + efy[k];
                    m += em[k];
                    nfx[k] = fx;
                    nfy[k] = fy;
                    nm[k] = m;
                    let inv_m = 1.0 / mass[k];
                    advance(&mut x[k], &mut vx[k], fx, inv_m, alpha, dt);
                    advance(&mut y[k], &mut vy[k], fy, inv_m, alpha, dt);
                    advance(&mut th[k], &mut om[k], m, 1.0 / inertia[k], alpha, dt);
                    kin[k] = [x[k], y[k], vx[k], vy[k], om[k], radius[k]];
                    let (dx, dy) = (x[k] - rx[k], y[k] - ry[k]);
                    let d2 = dx * dx + dy * dy;
                    // NaN fails every comparison; map it to ∞ so the max reports it.
                    d2max = if d2 <= d2max {
                        d2max
                    } else if d2.is_nan() {
                        f64::INFINITY
                    } else {
                        d2
                    };
                }
                d2max
            })
            // max is exact, associative and commutative: the reduction order cannot matter.
            .reduce(|| 0.0, f64::max)
    }

    fn move_walls(&mut self) {
        let dt = self.dt;
        let servo = self.servo;
        for k in 0..self.walls.len() {
            let side = self.walls[k].side;
            let v = match self.walls[k].control {
                WallControl::Fixed => 0.0,
                WallControl::Velocity(v) => v,
                WallControl::Servo { target_stress } => {
                    let area = self.wall_length(side) * self.thickness;
                    let w = &self.walls[k];
                    let df = target_stress * area - w.force;
                    let v = if w.stiffness > 0.0 {
                        servo.gain * df / (w.stiffness * dt)
                    } else if df > 0.0 {
                        servo.max_speed
                    } else {
                        0.0
                    };
                    v.clamp(-servo.max_speed, servo.max_speed)
                }
            };
            let w = &mut self.walls[k];
            let [nx, ny] = w.side.inward_normal();
            w.velocity = v;
            w.position += v * dt * (nx + ny);
        }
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
        self.pair_force = vec![[0.0; 4]; self.pairs.len()];
        for c in &mut self.pairs {
            c.refresh(&p.radius, &self.material);
        }
        self.radii_changed = false;
        self.kin = (0..n)
            .map(|i| [p.x[i], p.y[i], p.vx[i], p.vy[i], p.omega[i], p.radius[i]])
            .collect();
        // Adjacency: rows (grain i first, contiguous in the sorted list) and columns (grain j,
        // CSR in ascending pair order): the fixed summation order of the gather.
        let mut row = vec![0u32; n + 1];
        let mut cstart = vec![0u32; n + 1];
        for c in &self.pairs {
            row[c.i as usize + 1] += 1;
            cstart[c.j as usize + 1] += 1;
        }
        for i in 0..n {
            row[i + 1] += row[i];
            cstart[i + 1] += cstart[i];
        }
        let mut fill = cstart.clone();
        let mut col = vec![0u32; cstart[n] as usize];
        for (k, c) in self.pairs.iter().enumerate() {
            col[fill[c.j as usize] as usize] = k as u32;
            fill[c.j as usize] += 1;
        }
        self.row_start = row;
        self.col_start = cstart;
        self.col = col;
        // Wall candidates: grains whose gap to the wall is below the margin.
        self.wall_fx.iter_mut().for_each(|f| *f = 0.0);
        self.wall_fy.iter_mut().for_each(|f| *f = 0.0);
        for w in &mut self.walls {
            w.candidates.clear();
            for i in 0..n {
                if w.side.distance(w.position, p.x[i], p.y[i]) - p.radius[i] < self.margin {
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
        for (i, &r) in radii.iter().enumerate() {
            positive(&format!("radii[{i}]"), r)?;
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

    /// Every contact whose discs overlap (`U > 0`), grain–grain (bonded or not, loaded or not)
    /// and grain–wall, with its contact line. Normal forces follow the contact law at the current
    /// positions; shear forces are those of the last step.
    pub fn contacts(&self) -> Vec<Contact> {
        let mut out = Vec::with_capacity(self.pairs.len());
        self.contacts_into(&mut out);
        out
    }

    /// As [`World::contacts`], reusing `out`'s allocation.
    pub fn contacts_into(&self, out: &mut Vec<Contact>) {
        out.clear();
        let p = &self.particles;
        for c in &self.pairs {
            let (i, j) = (c.i as usize, c.j as usize);
            let (ri, rj) = (p.radius[i], p.radius[j]);
            let Some(ch) = circle_chord([p.x[i], p.y[i]], ri, [p.x[j], p.y[j]], rj) else {
                continue;
            };
            let kn = self.material.normal_stiffness(ri, rj);
            let mut fnormal = kn * (ch.overlap - c.u0);
            let bonded = c.status == BondStatus::Intact;
            if !bonded {
                fnormal = fnormal.max(0.0);
            }
            out.push(Contact {
                a: i,
                b: ContactPartner::Particle(j),
                normal_force: fnormal,
                shear_force: if ch.overlap > 0.0 { c.fs } else { 0.0 },
                overlap: ch.overlap,
                u0: c.u0,
                stiffness: kn,
                bonded,
                broken: matches!(c.status, BondStatus::Broken(_)),
                normal: ch.normal,
                chord: ch.ends,
            });
        }
        let kfac = self.wall_stiffness_factor * self.material.contact_modulus * 2.0;
        for w in &self.walls {
            for &c in &w.candidates {
                let i = c as usize;
                let r = p.radius[i];
                let d = w.side.distance(w.position, p.x[i], p.y[i]);
                let Some(ends) = wall_chord(w.side, w.position, [p.x[i], p.y[i]], r) else {
                    continue;
                };
                let u = r - d;
                let n = w.side.inward_normal();
                out.push(Contact {
                    a: i,
                    b: ContactPartner::Wall(w.side),
                    normal_force: (kfac * r * (u - w.u0[i])).max(0.0),
                    shear_force: 0.0,
                    overlap: u,
                    u0: w.u0[i],
                    stiffness: kfac * r,
                    bonded: false,
                    broken: false,
                    normal: [-n[0], -n[1]],
                    chord: ends,
                });
            }
        }
    }

    /// Creates a bond for every overlapping grain pair not yet bonded, with `U0` = its current
    /// overlap (force-free, spec §1), zeroes its shear force, and seats every grain overlapping a
    /// wall (`U0` of the wall contact = its overlap). Returns the number of new bonds.
    pub fn bond_overlapping(&mut self) -> usize {
        self.rebuild();
        let p = &self.particles;
        let mut count = 0;
        for c in &mut self.pairs {
            if c.status != BondStatus::None {
                continue;
            }
            let (i, j) = (c.i as usize, c.j as usize);
            let dx = p.x[j] - p.x[i];
            let dy = p.y[j] - p.y[i];
            let u = p.radius[i] + p.radius[j] - (dx * dx + dy * dy).sqrt();
            if u > 0.0 {
                c.status = BondStatus::Intact;
                c.u0 = u;
                c.fs = 0.0;
                c.fn_ = 0.0;
                count += 1;
            }
        }
        for w in &mut self.walls {
            for &c in &w.candidates {
                let i = c as usize;
                let u = p.radius[i] - w.side.distance(w.position, p.x[i], p.y[i]);
                if u > 0.0 {
                    w.u0[i] = u;
                }
            }
        }
        count
    }

    /// Adds bonds `(i, j, U0)` explicitly (packing import). Errors on bad indices, `i = j`,
    /// a negative `U0` or a pair bonded twice.
    pub fn add_bonds(&mut self, bonds: &[(usize, usize, f64)]) -> Result<(), DemError> {
        let n = self.len();
        let mut list: Vec<(u32, u32, f64)> = Vec::with_capacity(bonds.len());
        for &(a, b, u0) in bonds {
            for (name, v) in [("bond i", a), ("bond j", b)] {
                if v >= n {
                    return Err(DemError::IndexOutOfRange {
                        field: name.into(),
                        value: v,
                        count: n,
                    });
                }
            }
            if a == b {
                return Err(DemError::InvalidBond {
                    i: a,
                    j: b,
                    reason: "a grain cannot bond to itself".into(),
                });
            }
            crate::error::non_negative(&format!("u0 of bond {a}-{b}"), u0)?;
            list.push((a.min(b) as u32, a.max(b) as u32, u0));
        }
        list.sort_by_key(|p| (p.0, p.1));
        for k in 1..list.len() {
            if (list[k].0, list[k].1) == (list[k - 1].0, list[k - 1].1) {
                return Err(DemError::InvalidBond {
                    i: list[k].0 as usize,
                    j: list[k].1 as usize,
                    reason: "bonded twice".into(),
                });
            }
        }
        for c in &self.pairs {
            if c.status != BondStatus::None
                && list
                    .binary_search_by(|p| (p.0, p.1).cmp(&(c.i, c.j)))
                    .is_ok()
            {
                return Err(DemError::InvalidBond {
                    i: c.i as usize,
                    j: c.j as usize,
                    reason: "already bonded".into(),
                });
            }
        }
        // Merge the bonded records into the pair list (both sorted), then rebuild adjacency.
        let old = std::mem::take(&mut self.pairs);
        let mut merged = Vec::with_capacity(old.len() + list.len());
        let mut a = 0;
        for &(i, j, u0) in &list {
            while a < old.len() && (old[a].i, old[a].j) < (i, j) {
                merged.push(old[a]);
                a += 1;
            }
            let mut c = if a < old.len() && (old[a].i, old[a].j) == (i, j) {
                a += 1;
                old[a - 1]
            } else {
                Interaction::new(i, j)
            };
            c.status = BondStatus::Intact;
            c.u0 = u0;
            c.fs = 0.0;
            merged.push(c);
        }
        merged.extend_from_slice(&old[a..]);
        self.pairs = merged;
        self.rebuild();
        Ok(())
    }

    /// Sets the `U0` of grain `i`'s contact with the wall on `side` \[m\] (packing import).
    pub fn set_wall_seat(&mut self, i: usize, side: WallSide, u0: f64) -> Result<(), DemError> {
        let n = self.len();
        if i >= n {
            return Err(DemError::IndexOutOfRange {
                field: "wall seat particle".into(),
                value: i,
                count: n,
            });
        }
        crate::error::non_negative("wall seat u0", u0)?;
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!(
                "no {} wall for a seat of grain {i}",
                side.name()
            )));
        };
        w.u0[i] = u0;
        Ok(())
    }

    /// Every bond ever made (intact or broken), sorted by `(i, j)`: a stable order, since bonds
    /// are only created by [`World::bond_overlapping`] / [`World::add_bonds`].
    pub fn bonds(&self) -> Vec<Bond> {
        self.pairs
            .iter()
            .filter(|c| c.status != BondStatus::None)
            .map(|c| {
                let failure = match c.status {
                    BondStatus::Broken(f) => Some(f),
                    _ => None,
                };
                Bond {
                    i: c.i as usize,
                    j: c.j as usize,
                    u0: c.u0,
                    broken: failure.is_some(),
                    break_time: failure.map(|_| c.break_time),
                    failure,
                }
            })
            .collect()
    }

    /// Number of bonds ever made.
    pub fn bond_count(&self) -> usize {
        self.pairs
            .iter()
            .filter(|c| c.status != BondStatus::None)
            .count()
    }

    /// Number of broken bonds.
    pub fn broken_bond_count(&self) -> usize {
        self.pairs
            .iter()
            .filter(|c| matches!(c.status, BondStatus::Broken(_)))
            .count()
    }

    /// Number of candidate pairs in the neighbour list (a cost measure).
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    // ----- walls ---------------------------------------------------------------------------

    /// The walls, sorted by side (left, right, bottom, top).
    pub fn walls(&self) -> &[Wall] {
        &self.walls
    }

    /// The wall on `side`, if any.
    pub fn wall(&self, side: WallSide) -> Option<&Wall> {
        self.walls.iter().find(|w| w.side == side)
    }

    /// Changes how the wall on `side` moves.
    pub fn set_wall_control(
        &mut self,
        side: WallSide,
        control: WallControl,
    ) -> Result<(), DemError> {
        match control {
            WallControl::Velocity(v) => finite(&format!("walls.{}.velocity", side.name()), v)?,
            WallControl::Servo { target_stress } => finite(
                &format!("walls.{}.target_stress", side.name()),
                target_stress,
            )?,
            WallControl::Fixed => {}
        }
        let Some(w) = self.walls.iter_mut().find(|w| w.side == side) else {
            return Err(DemError::Walls(format!("there is no {} wall", side.name())));
        };
        w.control = control;
        w.velocity = 0.0;
        Ok(())
    }

    /// Removes the wall on `side` (e.g. the lateral walls for an unconfined test); returns it.
    pub fn remove_wall(&mut self, side: WallSide) -> Option<Wall> {
        let k = self.walls.iter().position(|w| w.side == side)?;
        let w = self.walls.remove(k);
        self.needs_rebuild = true;
        Some(w)
    }

    /// Adds a wall (no seats). Errors if a wall on that side exists.
    pub fn add_wall(&mut self, mut wall: Wall) -> Result<(), DemError> {
        finite(
            &format!("walls.{}.position", wall.side.name()),
            wall.position,
        )?;
        if self.wall(wall.side).is_some() {
            return Err(DemError::Walls(format!(
                "there is already a {} wall",
                wall.side.name()
            )));
        }
        wall.u0 = vec![0.0; self.len()];
        self.walls.push(wall);
        self.walls.sort_by_key(|w| w.side);
        self.needs_rebuild = true;
        Ok(())
    }

    /// Length of the wall on `side` used for its stress \[m\]: the distance between the two
    /// perpendicular walls, or the grains' extent where one of them is missing.
    pub fn wall_length(&self, side: WallSide) -> f64 {
        let (lo, hi) = if side.is_vertical() {
            (WallSide::Bottom, WallSide::Top)
        } else {
            (WallSide::Left, WallSide::Right)
        };
        if let (Some(a), Some(b)) = (self.wall(lo), self.wall(hi)) {
            return b.position - a.position;
        }
        let p = &self.particles;
        let (mut mn, mut mx) = (f64::INFINITY, f64::NEG_INFINITY);
        for i in 0..p.len() {
            let c = if side.is_vertical() { p.y[i] } else { p.x[i] };
            mn = mn.min(c - p.radius[i]);
            mx = mx.max(c + p.radius[i]);
        }
        mx - mn
    }

    /// Normal stress on the wall on `side`, `force / (length · t)`, compression positive \[Pa\].
    pub fn wall_stress(&self, side: WallSide) -> Option<f64> {
        let w = self.wall(side)?;
        Some(w.force / (self.wall_length(side) * self.thickness))
    }

    /// The box `[xmin, ymin, xmax, ymax]` of the four walls, if all four exist.
    pub fn wall_box(&self) -> Option<[f64; 4]> {
        Some([
            self.wall(WallSide::Left)?.position,
            self.wall(WallSide::Bottom)?.position,
            self.wall(WallSide::Right)?.position,
            self.wall(WallSide::Top)?.position,
        ])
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
        for c in &self.pairs {
            if c.fn_ != 0.0 || c.fs != 0.0 {
                sum += (c.fn_ * c.fn_ + c.fs * c.fs).sqrt();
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
        let filt = |v: &mut Vec<f64>| {
            let mut k = 0;
            v.retain(|_| {
                k += 1;
                keep[k - 1]
            });
        };
        for w in &mut self.walls {
            filt(&mut w.u0);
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
