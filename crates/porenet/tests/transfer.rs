//! Motion, remesh triggers and conservative transfer (issue 3, "must show" 2).

mod common;
use common::*;
use porenet::packing::Packing;
use porenet::*;
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// Random extensive fields: liquid mass, gas mass, fluid energy per VP; energy per solid cell.
fn random_fields(m: &Mesh, seed: u64) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
    let mut rng = Pcg64::seed_from_u64(seed);
    let mut vp = vec![Vec::new(), Vec::new(), Vec::new()];
    for i in 0..m.n_vp() {
        let v = m.vp_volume[i];
        vp[0].push(1000.0 * v * rng.random_range(0.1..1.0));
        vp[1].push(200.0 * v * rng.random_range(0.0..1.0));
        vp[2].push(4e6 * v * rng.random_range(0.5..1.5));
    }
    let solid = vec![(0..m.n_solid())
        .map(|i| 2.5e6 * m.solid_area[i] * m.params.thickness * rng.random_range(0.9..1.1))
        .collect()];
    (vp, solid)
}

fn totals(f: &[Vec<f64>]) -> Vec<f64> {
    f.iter().map(|v| v.iter().sum()).collect()
}

/// Totals must be conserved to 1e-12 relative (the bound; the transfer's weights of one
/// old cell sum to 1 up to a few ulps, so the drift is ~1e-15).
fn assert_conserved(before: &[f64], after: &[f64], what: &str) {
    for (k, (a, b)) in before.iter().zip(after).enumerate() {
        let rel = ((b - a) / a).abs();
        assert!(rel <= 1e-12, "{what}: field {k}: relative change {rel:e}");
    }
}

fn remesh(
    m: &mut Mesh,
    p: &Packing,
    vp: &mut [Vec<f64>],
    solid: &mut [Vec<f64>],
) -> TransferReport {
    let (tv, ts) = (totals(vp), totals(solid));
    let reason = needs_remesh(m, &p.input()).unwrap();
    let rep = remesh_and_transfer(m, &p.input(), reason, vp, solid).unwrap();
    assert_conserved(&tv, &totals(vp), "VP");
    assert_conserved(&ts, &totals(solid), "solid");
    assert_eq!(vp[0].len(), m.n_vp());
    assert_eq!(solid[0].len(), m.n_solid());
    rep
}

#[test]
fn random_moves_conserve_totals_over_many_remeshes() {
    let mut p = medium(200, 8e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let (mut vp, mut solid) = random_fields(&m, 1);
    let (tv, ts) = (totals(&vp), totals(&solid));
    let mut rng = Pcg64::seed_from_u64(7);
    for cycle in 0..8 {
        for g in 0..p.len() {
            p.x[g] += rng.random_range(-1e-5..1e-5);
            p.y[g] += rng.random_range(-1e-5..1e-5);
            p.theta[g] += rng.random_range(-0.01..0.01);
            p.radius[g] *= 1.0 + rng.random_range(-1e-3..1e-3);
            let w = p.walls;
            p.x[g] = p.x[g].clamp(w.x_min + 1e-6, w.x_max - 1e-6);
            p.y[g] = p.y[g].clamp(w.y_min + 1e-6, w.y_max - 1e-6);
        }
        move_mesh(&mut m, &p.input(), 1e-8).unwrap();
        let rep = remesh(&mut m, &p, &mut vp, &mut solid);
        if cycle == 0 {
            eprintln!("{rep:?}");
        }
    }
    // Accumulated over 8 remeshes: still ≤ 1e-12.
    assert_conserved(&tv, &totals(&vp), "VP after 8 remeshes");
    assert_conserved(&ts, &totals(&solid), "solid after 8 remeshes");
    assert_eq!(m.counters.total(), 8);
}

#[test]
fn contact_that_opens_a_gap() {
    let mut p = medium(201, 8e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let (mut vp, mut solid) = random_fields(&m, 2);
    // The first grain–grain contact: pull grain b away until a 1e-6 m gap opens.
    let c = (0..m.contacts.len())
        .find(|&c| matches!(m.contacts.partner[c], Partner::Grain(_)))
        .unwrap();
    let a = m.contacts.a[c] as usize;
    let Partner::Grain(b) = m.contacts.partner[c] else {
        unreachable!()
    };
    let b = b as usize;
    let (dx, dy) = (p.x[b] - p.x[a], p.y[b] - p.y[a]);
    let d = dx.hypot(dy);
    let shift = p.radius[a] + p.radius[b] - d + 1e-6;
    p.x[b] += dx / d * shift;
    p.y[b] += dy / d * shift;
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    let reason = needs_remesh(&m, &p.input()).unwrap();
    assert!(
        matches!(reason, Some(RemeshReason::ContactLost { .. })),
        "{reason:?}"
    );
    let rep = remesh(&mut m, &p, &mut vp, &mut solid);
    assert_eq!(m.counters.contact_lost, 1);
    assert!(rep.vp_identical > rep.vp_clipped, "{rep:?}");
    assert!(m
        .contacts
        .find(a as u32, Partner::Grain(b as u32))
        .is_none());
}

#[test]
fn new_contact_appears() {
    let mut p = medium(202, 8e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let (mut vp, mut solid) = random_fields(&m, 3);
    // The closest non-touching pair: push b onto a by 1e-6 m of overlap.
    let (_, near) = detect_contacts(&p.input(), 1e-4).unwrap();
    let k = (0..near.a.len())
        .find(|&k| matches!(near.partner[k], Partner::Grain(_)))
        .expect("a near pair");
    let a = near.a[k] as usize;
    let Partner::Grain(b) = near.partner[k] else {
        unreachable!()
    };
    let b = b as usize;
    let (dx, dy) = (p.x[b] - p.x[a], p.y[b] - p.y[a]);
    let d = dx.hypot(dy);
    let shift = d - (p.radius[a] + p.radius[b]) + 1e-6;
    p.x[b] -= dx / d * shift;
    p.y[b] -= dy / d * shift;
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    let reason = needs_remesh(&m, &p.input()).unwrap();
    // The pull may also break another contact of b; either trigger is a topology change.
    assert!(
        matches!(
            reason,
            Some(RemeshReason::ContactAppeared { .. } | RemeshReason::ContactLost { .. })
        ),
        "{reason:?}"
    );
    remesh(&mut m, &p, &mut vp, &mut solid);
    assert!(m
        .contacts
        .find(a as u32, Partner::Grain(b as u32))
        .is_some());
}

/// Three overlapping grains around a small triangular pore, plus a free grain.
fn pore_trio(r: f64) -> Packing {
    let s = 1.0e-3;
    let (cx, cy) = (2.5e-3, 2.5e-3);
    let mut x = vec![];
    let mut y = vec![];
    for k in 0..3 {
        let a = std::f64::consts::FRAC_PI_2 + k as f64 * std::f64::consts::TAU / 3.0;
        x.push(cx + s / 3f64.sqrt() * a.cos());
        y.push(cy + s / 3f64.sqrt() * a.sin());
    }
    x.push(4.2e-3);
    y.push(4.2e-3);
    Packing {
        x,
        y,
        radius: vec![r, r, r, 0.3e-3],
        theta: vec![0.0, 1.0, 2.0, 3.0],
        walls: walls(5e-3, 5e-3),
    }
}

#[test]
fn closing_pore_hands_its_mass_on() {
    // s/√3 = 0.577 mm: with r = 0.55 mm the trio encloses a pore; with r = 0.60 mm it is closed.
    let mut p = pore_trio(0.55e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    assert!(
        m.n_regions >= 2,
        "the trio must enclose its own pore region"
    );
    let (mut vp, mut solid) = random_fields(&m, 4);
    for r in p.radius[..3].iter_mut() {
        *r = 0.60e-3;
    }
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    let rep = remesh(&mut m, &p, &mut vp, &mut solid);
    assert_eq!(m.n_regions, 1, "the pore must be closed");
    // The closed pore's VPs overlap no new VP: their content goes to the nearest surviving VP.
    assert!(
        rep.vp_nearest_fallback + rep.vp_region_fallback > 0,
        "{rep:?}"
    );
}

#[test]
fn uniform_density_stays_uniform_where_geometry_persists() {
    let mut p = medium(203, 8e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let rho = 1000.0;
    let mut vp = vec![m
        .vp_volume
        .clone()
        .iter()
        .map(|v| rho * v)
        .collect::<Vec<f64>>()];
    let mut solid: Vec<Vec<f64>> = vec![m.solid_area.clone()];
    // Move one grain in the middle; far from it the mesh is unchanged.
    let g = (0..p.len())
        .min_by(|&a, &b| {
            let da = (p.x[a] - 4e-3).hypot(p.y[a] - 4e-3);
            let db = (p.x[b] - 4e-3).hypot(p.y[b] - 4e-3);
            da.total_cmp(&db)
        })
        .unwrap();
    p.x[g] += 2e-5;
    p.theta[g] += 0.05;
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    remesh(&mut m, &p, &mut vp, &mut solid);
    let reach = 4.0 * p.r_max();
    let mut far = 0;
    for i in 0..m.n_vp() {
        let c = m.vp_centroid(i);
        if (c[0] - p.x[g]).hypot(c[1] - p.y[g]) > reach {
            far += 1;
            let dens = vp[0][i] / m.vp_volume[i];
            // Identical triangles are mapped 1:1: density to round-off.
            assert!(((dens - rho) / rho).abs() < 1e-12, "VP {i}: density {dens}");
        }
    }
    assert!(far > m.n_vp() / 2, "too few far VPs ({far})");
}

#[test]
fn motion_keeps_the_tiling_and_gives_dv_dt() {
    let mut p = medium(204, 8e-3);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let box_area = p.walls.area();
    // Thermal expansion of one grain by 1e-4 (a few kelvin): pore volume shrinks by exactly the
    // solid area gained, and the box is still tiled.
    let g = p.len() / 2;
    let dt = 1e-6;
    let solid0 = m.total_solid_area();
    let vp0 = m.total_vp_area();
    p.radius[g] *= 1.0 + 1e-4;
    move_mesh(&mut m, &p.input(), dt).unwrap();
    update_solid_areas(&mut m);
    let (solid1, vp1) = (m.total_solid_area(), m.total_vp_area());
    assert!(((solid1 + vp1 - box_area) / box_area).abs() < 1e-12);
    let dvdt: f64 = m.vp_dvdt.iter().sum();
    let t = m.params.thickness;
    // Σ dV/dt = ΔV_pores/dt = −Δ(solid)·t/dt; both are differences of ~1e-8 m² areas, so the
    // comparison holds to ~1e-9 relative of the change.
    let expect = (vp1 - vp0) * t / dt;
    assert!(
        ((dvdt - expect) / expect).abs() < 1e-9,
        "{dvdt} vs {expect}"
    );
    assert!(expect < 0.0 && solid1 > solid0);
    assert!(needs_remesh(&m, &p.input()).unwrap().is_none());
    // Rigid translation of everything by a small vector leaves VP areas unchanged.
    let mut q = p.clone();
    for g in 0..q.len() {
        q.x[g] += 1e-6;
        q.y[g] -= 2e-6;
    }
    q.walls.x_min += 1e-6;
    q.walls.x_max += 1e-6;
    q.walls.y_min -= 2e-6;
    q.walls.y_max -= 2e-6;
    let mut m2 = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let a0 = m2.vp_area.clone();
    let mut prm = m2.params;
    prm.slot.x_center += 1e-6;
    m2.params = prm;
    move_mesh(&mut m2, &q.input(), dt).unwrap();
    for i in 0..a0.len() {
        // Translation changes areas only by round-off of the coordinates (~1e-19 m on 1e-3 m).
        assert!(((m2.vp_area[i] - a0[i]) / a0[i]).abs() < 1e-8, "VP {i}");
    }
}

#[test]
fn motion_trigger_is_counted() {
    let mut p = loose(300, 8e-3, 2e-5);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let (mut vp, mut solid) = random_fields(&m, 5);
    assert!(needs_remesh(&m, &p.input()).unwrap().is_none());
    // A rotation of 0.2 rad moves the rim by 0.2·R > 0.05·d_min.
    p.theta[0] += 0.2;
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    let reason = needs_remesh(&m, &p.input()).unwrap();
    assert!(
        matches!(reason, Some(RemeshReason::Motion { grain: Some(0), .. })),
        "{reason:?}"
    );
    remesh(&mut m, &p, &mut vp, &mut solid);
    assert_eq!(m.counters.motion, 1);
    assert_eq!(m.counters.total(), 1);
}

#[test]
fn bad_field_length_is_an_error() {
    let p = loose(301, 8e-3, 2e-5);
    let mut m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let mut vp = vec![vec![0.0; m.n_vp() + 1]];
    let e = remesh_and_transfer(&mut m, &p.input(), None, &mut vp, &mut []).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::FieldLength {
                what: "VP",
                index: 0,
                ..
            }
        ),
        "{e}"
    );
}

/// The moved mesh is the mesh a rebuild would give: after small random moves, rotations and
/// radius changes (no trigger fires, so the topology is the same), every vertex of the moved
/// mesh is where a fresh build of the new geometry puts it, and the VP areas agree. Guards the
/// per-grain / per-contact grouping of the motion rules.
#[test]
fn moved_vertices_match_a_rebuild() {
    for (seed, p0) in [(1u64, dense(410, 8e-3)), (2, medium(411, 8e-3))] {
        let prm = params(&p0, 16);
        let mut m = build_mesh(&p0.input(), &prm).unwrap();
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut p = p0.clone();
        for g in 0..p.len() {
            p.x[g] += 1e-8 * rng.random_range(-1.0..1.0);
            p.y[g] += 1e-8 * rng.random_range(-1.0..1.0);
            p.theta[g] += 1e-5 * rng.random_range(-1.0..1.0);
            p.radius[g] *= 1.0 + 1e-7 * rng.random_range(-1.0..1.0);
        }
        move_mesh(&mut m, &p.input(), 1e-6).unwrap();
        assert!(needs_remesh(&m, &p.input()).unwrap().is_none());
        let fresh = build_mesh(&p.input(), &prm).unwrap();
        assert_eq!(m.vp_tri, fresh.vp_tri, "seed {seed}: topology changed");
        assert_eq!(
            m.solid_tri, fresh.solid_tri,
            "seed {seed}: topology changed"
        );
        for v in 0..m.vxy.len() {
            // Arc vertices: the build's offsets rotated by a Taylor series vs the grid angle
            // evaluated directly, both on ~1e-2 m coordinates (ulp 2e-18 m); 1e-15 m allows a few
            // hundred ulps and is 1e-12 of the grain size. Other vertices use the build's own
            // formulas.
            let d = (m.vxy[v][0] - fresh.vxy[v][0])
                .abs()
                .max((m.vxy[v][1] - fresh.vxy[v][1]).abs());
            assert!(d < 1e-15, "seed {seed}: vertex {v} off by {d:e} m");
        }
        for i in 0..m.n_vp() {
            // Areas of ~1e-9 m² from vertices agreeing to 1e-15 m on ~1e-4 m edges.
            let rel = (m.vp_area[i] - fresh.vp_area[i]).abs() / fresh.vp_area[i];
            assert!(rel < 1e-9, "seed {seed}: VP {i} area differs by {rel:e}");
        }
    }
}

/// Two free grains 1e-7 m apart in a box (no contact at build time).
fn near_pair(r: f64) -> Packing {
    let gap = 1e-7;
    Packing {
        x: vec![2.5e-3 - r - 0.5 * gap, 2.5e-3 + r + 0.5 * gap],
        y: vec![2.5e-3, 2.5e-3],
        radius: vec![r, r],
        theta: vec![0.3, 1.1],
        walls: walls(5e-3, 5e-3),
    }
}

/// Moves grain 1 along x so the pair overlaps by `overlap` m.
fn set_overlap(p: &mut Packing, overlap: f64) {
    p.x[1] = p.x[0] + p.radius[0] + p.radius[1] - overlap;
}

#[test]
fn contact_appearance_has_hysteresis() {
    let r = 0.5e-3;
    let mut p = near_pair(r);
    let mut prm = params(&p, 16);
    // Threshold 2e-3·d_min = 2 µm (d_min = 2r) of overlap; the chord sagitta r·(1 − cos(π/16)) = 9.6 µm, so
    // a 1 µm overlap of the discs leaves the polygonal mesh valid.
    prm.contact_appear_fraction = 2e-3;
    let mut m = build_mesh(&p.input(), &prm).unwrap();
    assert_eq!(m.contacts.len(), 0);
    // Inside the band: the discs overlap by 1 µm, no trigger and every VP keeps positive area.
    set_overlap(&mut p, 1e-6);
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    assert_eq!(needs_remesh(&m, &p.input()).unwrap(), None);
    assert!(m.vp_area.iter().all(|&a| a > 0.0));
    // The same overlap without the band is a new contact.
    let mut m0 = build_mesh(&near_pair(r).input(), &params(&p, 16)).unwrap();
    move_mesh(&mut m0, &p.input(), 1e-8).unwrap();
    assert!(matches!(
        needs_remesh(&m0, &p.input()).unwrap(),
        Some(RemeshReason::ContactAppeared { a: 0, .. })
    ));
    // Past the band (3 µm > 2 µm): a new contact.
    set_overlap(&mut p, 3e-6);
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    let reason = needs_remesh(&m, &p.input()).unwrap();
    assert!(
        matches!(reason, Some(RemeshReason::ContactAppeared { a: 0, .. })),
        "{reason:?}"
    );
    // Built as a contact, it is lost at zero overlap (the band is one-sided), and a pair that
    // then chatters inside the band does not rebuild again.
    m = build_mesh(&p.input(), &prm).unwrap();
    assert_eq!(m.contacts.len(), 1);
    set_overlap(&mut p, -1e-8);
    move_mesh(&mut m, &p.input(), 1e-8).unwrap();
    assert!(matches!(
        needs_remesh(&m, &p.input()).unwrap(),
        Some(RemeshReason::ContactLost { contact: 0 })
    ));
    m = build_mesh(&p.input(), &prm).unwrap();
    for overlap in [1e-6, -1e-8, 1.5e-6, 5e-7] {
        set_overlap(&mut p, overlap);
        move_mesh(&mut m, &p.input(), 1e-8).unwrap();
        assert_eq!(needs_remesh(&m, &p.input()).unwrap(), None, "{overlap}");
    }
}

#[test]
fn contact_appear_fraction_out_of_range_is_an_error() {
    let p = near_pair(0.5e-3);
    for bad in [-1e-3, 0.2, f64::NAN] {
        let mut prm = params(&p, 16);
        prm.contact_appear_fraction = bad;
        let e = build_mesh(&p.input(), &prm).unwrap_err().to_string();
        assert!(e.contains("contact_appear_fraction"), "{e}");
    }
}
