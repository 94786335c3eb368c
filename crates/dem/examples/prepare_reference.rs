//! Prepares and confines the reference specimen and prints a summary.
//!
//! `cargo run --release -p porefrac-dem --example prepare_reference [seed] [size_mm]`

use dem::{confine, prepare, Confinement, Material, SpecimenSpec};
use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let mut spec = SpecimenSpec::reference();
    if let Some(s) = args.get(1) {
        spec.seed = s.parse()?;
    }
    if let Some(s) = args.get(2) {
        let l: f64 = s.parse()?;
        spec.width = l * 1e-3;
        spec.height = l * 1e-3;
    }
    let t0 = Instant::now();
    let (mut world, rep) = prepare(&spec, &Material::table1())?;
    println!("prepared in {:.2} s: {rep:#?}", t0.elapsed().as_secs_f64());
    println!(
        "dt = {:e} s, critical {:e} s, pairs {}",
        world.time_step(),
        world.critical_time_step(),
        world.pair_count()
    );
    let t1 = Instant::now();
    let c = confine(&mut world, &Confinement::reference())?;
    println!("confined in {:.2} s: {c:#?}", t1.elapsed().as_secs_f64());
    Ok(())
}
