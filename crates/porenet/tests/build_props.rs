//! Property tests of the mesh build over seeded packings (issue 3, "must show" 1).

mod common;
use common::*;
use porenet::packing::Packing;
use porenet::{
    build_mesh, fluid_forces, FluidForces, FluidLoads, Mesh, MeshError, Partner, Wall, NONE,
};

/// The packing set: dense (≈5 % porosity), medium, loose with 1e-9 m gaps, size ratio 10, and
/// the hand-made edge cases. 28 packings.
fn packings() -> Vec<(String, Packing)> {
    let mut v = Vec::new();
    for s in 0..6 {
        v.push((format!("dense{s}"), dense(100 + s, 8e-3)));
    }
    for s in 0..6 {
        v.push((format!("medium{s}"), medium(200 + s, 8e-3)));
    }
    for s in 0..6 {
        // Loose packings; half of them with 1e-9 m minimum gaps between grains.
        let gap = if s % 2 == 0 { 1e-9 } else { 2e-5 };
        v.push((format!("loose{s}"), loose(300 + s, 8e-3, gap)));
    }
    for s in 0..4 {
        v.push((format!("ratio10_{s}"), ratio10(400 + s, 10e-3)));
    }
    v.push(("edge_cases".into(), edge_cases()));
    // Near-tangent pairs: a dense packing whose grains are shrunk so many pairs end up with
    // overlaps or gaps of ~1e-9 m.
    for s in 0..5 {
        let mut p = medium(500 + s, 8e-3);
        near_tangent(&mut p);
        v.push((format!("near_tangent{s}"), p));
    }
    v
}

/// Moves the second grain of every 3rd overlapping pair so that the pair is 1e-9 m apart or
/// 1e-9 m overlapping.
fn near_tangent(p: &mut Packing) {
    let (contacts, _) = porenet::detect_contacts(&p.input(), 0.0).unwrap();
    let mut moved = vec![false; p.len()];
    for c in (0..contacts.len()).step_by(3) {
        if let porenet::Partner::Grain(b) = contacts.partner[c] {
            let (a, b) = (contacts.a[c] as usize, b as usize);
            if moved[a] || moved[b] {
                continue;
            }
            let (dx, dy) = (p.x[b] - p.x[a], p.y[b] - p.y[a]);
            let d = dx.hypot(dy);
            let target = p.radius[a] + p.radius[b] + if c % 2 == 0 { 1e-9 } else { -1e-9 };
            let (nx, ny) = (p.x[a] + dx / d * target, p.y[a] + dy / d * target);
            let w = &p.walls;
            if nx > w.x_min && nx < w.x_max && ny > w.y_min && ny < w.y_max {
                p.x[b] = nx;
                p.y[b] = ny;
                moved[a] = true;
                moved[b] = true;
            }
        }
    }
}

fn check_mesh(name: &str, p: &Packing, m: &Mesh) {
    let box_area = p.walls.area();
    // Every contact is found from either grain, and a hint (right, wrong, out of range) never
    // changes the answer; a pair that is not a contact is not found.
    let cs = &m.contacts;
    for k in 0..cs.len() {
        let (a, partner) = (cs.a[k], cs.partner[k]);
        let mut asks = vec![(a, partner)];
        if let Partner::Grain(b) = partner {
            asks.push((b, Partner::Grain(a)));
        }
        for (x, q) in asks {
            for hint in [k, k.wrapping_sub(1), k + 1, 0, usize::MAX] {
                assert_eq!(cs.find_hinted(x, q, hint), Some(k), "{name}: contact {k}");
            }
        }
        let stranger = Partner::Grain(p.len() as u32 + 1);
        assert_eq!(cs.find_hinted(a, stranger, k), None, "{name}");
    }
    // Every triangle positive (spade's exact predicates give CCW triangles; the f64 area of a
    // 1e-9 m sliver is still far above round-off).
    assert_eq!(m.stats.nonpositive_triangles, 0, "{name}");
    assert!(m.vp_area.iter().all(|&a| a > 0.0), "{name}: VP area ≤ 0");
    assert!(
        m.solid_area.iter().all(|&a| a > 0.0),
        "{name}: solid area ≤ 0"
    );
    // Σ solid + Σ VP = box area: the triangles tile the box; the tolerance is a few hundred
    // ulps of the sum of ~10⁴ positive terms.
    let tot = m.total_vp_area() + m.total_solid_area();
    assert!(
        ((tot - box_area) / box_area).abs() < 1e-12,
        "{name}: area error {:e}",
        (tot - box_area) / box_area
    );
    // Each grain's meshed area against its exact clipped disc: the inscribed polygon misses at
    // most πR²φ²/6 (one circular segment R²(φ − sin φ)/2 ≤ R²φ³/12 per arc segment of angle
    // φ ≤ 1.3·2π/n_seg) and never exceeds the exact area (beyond round-off).
    let phi = 1.3 * std::f64::consts::TAU / m.params.n_seg as f64;
    for g in 0..p.len() {
        let exact = m.grain_exact_area[g];
        let poly = m.grain_solid_area(g);
        let r = p.radius[g];
        let bound = std::f64::consts::PI * r * r * phi * phi / 6.0;
        assert!(
            poly <= exact + 1e-12 * exact.max(r * r) && exact - poly <= bound,
            "{name}: grain {g}: polygon {poly:e} vs exact {exact:e} (bound {bound:e})"
        );
    }
    // Every contact line has exactly one S2S channel, and every S2S channel is a contact line.
    let with_line = m.contact_s2s.iter().filter(|&&s| s != NONE).count();
    assert_eq!(with_line, m.s2s.contact.len(), "{name}");
    assert_eq!(
        with_line + m.stats.contacts_without_line,
        m.contacts.len(),
        "{name}"
    );
    for (s, &c) in m.s2s.contact.iter().enumerate() {
        assert_eq!(m.contact_s2s[c as usize], s as u32, "{name}");
        assert!(m.s2s.length[s] > 0.0, "{name}");
    }
    // T2T channels: positive geometry, aperture by Eq. 9.
    for k in 0..m.t2t.vp_a.len() {
        let h = m.params.gamma * m.t2t.edge[k] * m.t2t.omega[k].sin();
        assert!(
            (m.t2t.aperture[k] - h).abs() <= 1e-15 * h.abs().max(1e-30),
            "{name}"
        );
        assert!(m.t2t.length[k] > 0.0 && m.t2t.edge[k] > 0.0, "{name}");
    }
    // Regions: every T2T joins two VPs of the same region.
    for k in 0..m.t2t.vp_a.len() {
        assert_eq!(
            m.vp_region[m.t2t.vp_a[k] as usize],
            m.vp_region[m.t2t.vp_b[k] as usize]
        );
    }
    uniform_pressure_balances(name, p, m);
}

/// A uniform pressure gives zero net force and moment on every grain: the segments each grain
/// is loaded on close its polygon. Tolerance: 1e-11 of the force scale P·t·2πR (round-off of
/// sums of ~50 terms of that size, with positions relative to the centre).
fn uniform_pressure_balances(name: &str, p: &Packing, m: &Mesh) {
    let pres = 15e6;
    let vp_p = vec![pres; m.n_vp()];
    let loads = FluidLoads {
        vp_pressure: &vp_p,
        s2s_pressure: None,
        slot_pressure: Some(pres),
        t2t_shear: None,
        s2s_shear: None,
    };
    let mut f = FluidForces::default();
    fluid_forces(m, &p.input(), &loads, &mut f).unwrap();
    let t = m.params.thickness;
    for g in 0..p.len() {
        if m.grain_solid_area(g) == 0.0 {
            continue;
        }
        let r = p.radius[g];
        let scale = pres * t * std::f64::consts::TAU * r;
        assert!(
            f.fx[g].abs() < 1e-11 * scale && f.fy[g].abs() < 1e-11 * scale,
            "{name}: grain {g}: net force ({:e}, {:e}) N, scale {scale:e}",
            f.fx[g],
            f.fy[g]
        );
        assert!(
            f.moment[g].abs() < 1e-11 * scale * r,
            "{name}: grain {g}: net moment {:e} N·m",
            f.moment[g]
        );
    }
}

#[test]
fn property_packings() {
    let set = packings();
    assert!(set.len() >= 24);
    let (mut pockets, mut whole) = (0, 0);
    for (name, p) in &set {
        for n_seg in [8, 16] {
            let m =
                build_mesh(&p.input(), &params(p, n_seg)).unwrap_or_else(|e| panic!("{name}: {e}"));
            check_mesh(name, p, &m);
            if m.stats.pocket_triangulation {
                pockets += 1;
            } else {
                whole += 1;
            }
        }
    }
    // Both triangulation paths (pockets, and one CDT of the box) must have been checked.
    eprintln!("pocket path {pockets}, whole-box path {whole}");
    assert!(pockets > 0 && whole > 0);
}

#[test]
fn dense_specimen_is_dense_and_has_overlaps() {
    // The generator must deliver what the property test claims to cover.
    let p = dense(100, 8e-3);
    assert!(p.porosity().unwrap() <= 0.05 + 1e-12);
    let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    let triples = m
        .contacts
        .a
        .iter()
        .zip(&m.contacts.partner)
        .filter(|(_, q)| matches!(q, porenet::Partner::Wall(_)))
        .count();
    assert!(triples > 0, "no wall contacts");
    assert!(m.contacts.len() > p.len(), "coordination too low");
}

#[test]
fn polygon_area_converges_second_order() {
    // E(n) = Σ|exact − polygon| / Σ exact over a medium packing. For arcs split into segments of
    // angle φ ∝ 1/n the missing segments scale as φ², so E(n)/E(2n) → 4 (rate 2). Arc vertices
    // sit on a body-fixed grid, which makes single ratios noisy; the fitted rate over
    // n = 16…256 must lie within 2 ± 0.25.
    let p = medium(200, 8e-3);
    let mut errs = Vec::new();
    let ns = [16usize, 32, 64, 128, 256];
    for &n in &ns {
        let m = build_mesh(&p.input(), &params(&p, n)).unwrap();
        let (mut e, mut s) = (0.0, 0.0);
        for g in 0..p.len() {
            e += (m.grain_exact_area[g] - m.grain_solid_area(g)).abs();
            s += m.grain_exact_area[g];
        }
        errs.push(e / s);
    }
    // Least-squares slope of log E against log n.
    let xs: Vec<f64> = ns.iter().map(|&n| (n as f64).ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let (mx, my) = (xs.iter().sum::<f64>() / 5.0, ys.iter().sum::<f64>() / 5.0);
    let slope = xs
        .iter()
        .zip(&ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>()
        / xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    eprintln!("area errors {errs:?}, rate {:.3}", -slope);
    assert!((-slope - 2.0).abs() < 0.25, "rate {}", -slope);
}

#[test]
fn exact_area_matches_closed_form_lens() {
    // Two equal grains overlapping by U: each keeps its disc minus the circular segment beyond
    // the chord at distance a = d/2: A = πR² − (R²·acos(a/R) − a·sqrt(R² − a²)).
    let r = 0.5e-3;
    let d = 0.8e-3;
    let p = Packing {
        x: vec![2e-3, 2e-3 + d],
        y: vec![2e-3, 2e-3],
        radius: vec![r, r],
        theta: vec![0.0, 0.0],
        walls: walls(5e-3, 4e-3),
    };
    let a = d / 2.0;
    let expect =
        std::f64::consts::PI * r * r - (r * r * (a / r).acos() - a * (r * r - a * a).sqrt());
    let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    for g in 0..2 {
        // Closed form vs the region's shoelace + segment formula: round-off only.
        assert!((m.grain_exact_area[g] - expect).abs() < 1e-13 * expect);
    }
    assert_eq!(m.s2s.contact.len(), 1);
    // The chord length is 2·sqrt(R² − a²).
    assert!((m.s2s.length[0] - 2.0 * (r * r - a * a).sqrt()).abs() < 1e-15);
}

#[test]
fn build_is_deterministic_across_thread_counts() {
    let p = dense(101, 8e-3);
    let prm = params(&p, 16);
    let build = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
            .install(|| build_mesh(&p.input(), &prm).unwrap())
    };
    let (a, b) = (build(1), build(2));
    assert_eq!(a.vxy, b.vxy);
    assert_eq!(a.vp_tri, b.vp_tri);
    assert_eq!(a.solid_tri, b.solid_tri);
    assert_eq!(a.t2t, b.t2t);
    assert_eq!(a.s2s, b.s2s);
}

#[test]
fn bad_input_is_an_error_naming_the_grain() {
    let mut p = edge_cases();
    p.radius[4] = f64::NAN;
    let e = build_mesh(&p.input(), &params(&edge_cases(), 16)).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::NonFinite {
                grain: 4,
                field: "radius",
                ..
            }
        ),
        "{e}"
    );
    let mut p = edge_cases();
    p.radius[2] = -1.0;
    let e = build_mesh(&p.input(), &params(&edge_cases(), 16)).unwrap_err();
    assert!(matches!(e, MeshError::BadRadius { grain: 2, .. }), "{e}");
    let mut p = edge_cases();
    p.x[1] = -1e-3;
    let e = build_mesh(&p.input(), &params(&edge_cases(), 16)).unwrap_err();
    assert!(
        matches!(e, MeshError::CentreOutsideBox { grain: 1, .. }),
        "{e}"
    );
    // A small grain inside a big one has no contact line.
    let mut p = edge_cases();
    p.x.push(p.x[3] + 1e-5);
    p.y.push(p.y[3]);
    p.radius.push(1e-4);
    p.theta.push(0.0);
    let e = build_mesh(&p.input(), &params(&edge_cases(), 16)).unwrap_err();
    assert!(
        matches!(
            e,
            MeshError::GrainInsideGrain {
                inner: 11,
                outer: 3,
                ..
            }
        ),
        "{e}"
    );
    assert!(e.to_string().contains("grain 11"));
    let mut p = edge_cases();
    p.y.pop();
    let e = build_mesh(&p.input(), &params(&edge_cases(), 16)).unwrap_err();
    assert!(matches!(e, MeshError::LengthMismatch { .. }), "{e}");
    let mut prm = params(&edge_cases(), 16);
    prm.n_seg = 2;
    let e = build_mesh(&edge_cases().input(), &prm).unwrap_err();
    assert!(e.to_string().contains("n_seg"), "{e}");
}

#[test]
fn slot_and_wall_segments() {
    let p = edge_cases();
    let m = build_mesh(&p.input(), &params(&p, 16)).unwrap();
    // Grain 7 sits over the slot (x = 3 mm, cut by the bottom wall): the slot is covered by
    // its wall cut where the grain is, by VPs elsewhere.
    let (lo, hi) = m.params.slot.extent();
    let mut covered = 0.0;
    for segs in [&m.vp_wall, &m.solid_wall] {
        for k in 0..segs.cell.len() {
            if segs.in_slot[k] {
                covered += m.seg_length(segs.v0[k], segs.v1[k]);
            }
        }
    }
    // The slot ends are vertices, so the in-slot segments tile the slot exactly.
    assert!((covered - (hi - lo)).abs() < 1e-15, "covered {covered}");
    // Grain 7's wall contact line covers part of the slot: its S2S is listed as slot-fed.
    let c7 = m.contacts.find(7, Partner::Wall(Wall::Bottom)).unwrap();
    assert_eq!(m.slot_s2s, vec![m.contact_s2s[c7]]);
    // Its wall cut (half chord sqrt(0.5² − 0.35²) = 0.357 mm) covers the whole 0.5 mm slot, so
    // no VP touches the slot.
    assert!(m.slot_vps.is_empty());
    // The wall segments (VP + solid) tile the box perimeter.
    let mut per = 0.0;
    for segs in [&m.vp_wall, &m.solid_wall] {
        for k in 0..segs.cell.len() {
            per += m.seg_length(segs.v0[k], segs.v1[k]);
        }
    }
    let w = &p.walls;
    let expect = 2.0 * (w.x_max - w.x_min + w.y_max - w.y_min);
    assert!((per - expect).abs() < 1e-14);
}
