//! Times `World::step` on a confined specimen (prepared once and cached as CSV in /tmp).
//!
//! `cargo run --release -p porefrac-dem --example step_timing [size_mm] [threads] [steps]`

use dem::{confine, prepare, Confinement, Material, Packing, SpecimenSpec, Wall, World};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let size: f64 = args.get(1).map(|s| s.parse()).transpose()?.unwrap_or(30.0);
    let threads: usize = args.get(2).map(|s| s.parse()).transpose()?.unwrap_or(1);
    let steps: u64 = args
        .get(3)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(20_000);
    let path = format!("/tmp/porefrac_dem_confined_{size}.csv");
    let mut world = if let Ok(p) = Packing::read_csv(&path) {
        let walls = Wall::box_walls(p.bounds.unwrap());
        World::from_packing(&p, Material::table1(), walls)?
    } else {
        let spec = SpecimenSpec {
            width: size * 1e-3,
            height: size * 1e-3,
            ..SpecimenSpec::reference()
        };
        let (mut w, _) = prepare(&spec, &Material::table1())?;
        // Large boxes are timed bonded and at rest (every bonded pair is evaluated in full, so
        // a step costs what a confined one does); their confinement takes ~40 000 steps.
        if size <= 50.0 {
            confine(&mut w, &Confinement::reference())?;
        }
        w.to_packing().write_csv(&path)?;
        w
    };
    let c = Confinement::reference();
    for s in [dem::WallSide::Left, dem::WallSide::Right] {
        world.set_wall_control(
            s,
            dem::WallControl::Servo {
                target_stress: c.stress_x,
            },
        )?;
    }
    world.set_wall_control(
        dem::WallSide::Top,
        dem::WallControl::Servo {
            target_stress: c.stress_y,
        },
    )?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| -> Result<(), dem::DemError> {
        world.run(1000)?;
        let t = Instant::now();
        world.run(steps)?;
        let el = t.elapsed().as_secs_f64();
        println!(
            "{} grains, {} pairs, {threads} thread(s): {:.2} µs/step, {} rebuilds",
            world.len(),
            world.pair_count(),
            el / steps as f64 * 1e6,
            world.rebuilds()
        );
        // Bitwise fingerprint of the state, to check that an optimisation changes no bit.
        let p = world.particles();
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for a in [p.x(), p.y(), p.theta(), p.vx(), p.vy(), p.omega()] {
            for v in a {
                h = (h ^ v.to_bits()).wrapping_mul(0x0100_0000_01b3);
            }
        }
        println!("state fingerprint {h:016x}");
        Ok(())
    })?;
    Ok(())
}
