//! Empirical stability limit of the time step on the confined reference specimen: undamped
//! runs at dt = f·sqrt(m_min/Kn_max) for several f; prints the kinetic energy after each run.
//!
//! `cargo run --release -p porefrac-dem --example stability_scan`

use dem::{confine, prepare, Confinement, Material, SpecimenSpec};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (mut w0, _) = prepare(&SpecimenSpec::reference(), &Material::table1())?;
    confine(&mut w0, &Confinement::reference())?;
    let crit = w0.critical_time_step();
    println!("critical sqrt(m_min/Kn_max) = {crit:e} s");
    for f in [0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.85, 1.0] {
        let mut w = w0.clone();
        let mut m = *w.material();
        m.damping = 0.0;
        w.set_material(m)?;
        w.set_time_step(f * crit)?;
        // Kick: a small random-free perturbation (every grain 1 mm/s along x) to excite modes.
        let n = w.len();
        for i in 0..n {
            let s = if i % 2 == 0 { 1e-3 } else { -1e-3 };
            w.particles_mut().set_velocity(i, s, -s, 0.0);
        }
        let e0 = w.kinetic_energy();
        let r = w.run(20_000);
        println!(
            "f = {f:4}: {} KE/KE0 = {:e}",
            if r.is_ok() { "ok     " } else { "blew up" },
            w.kinetic_energy() / e0
        );
    }
    Ok(())
}
