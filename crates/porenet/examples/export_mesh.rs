//! Builds the mesh of a packing file and exports its arrays as CSV for `scripts/plot_mesh.py`.
//!
//! `cargo run -p porefrac-porenet --release --example export_mesh -- PACKING.csv OUTDIR [n_seg]`
//!
//! The box comes from the file's `# box` section (the DEM writes it); thickness `t = 2·R_max`,
//! a 0.5 mm slot centred on the bottom wall.

use porenet::packing::read_packing_csv;
use porenet::{build_mesh, MeshParams};
use std::fmt::Write as _;
use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        return Err("usage: export_mesh PACKING.csv OUTDIR [n_seg]".into());
    }
    let p = read_packing_csv(&PathBuf::from(&args[1]), None)?;
    let out = PathBuf::from(&args[2]);
    std::fs::create_dir_all(&out)?;
    let mut prm = MeshParams::new(&p.walls, 2.0 * p.r_max());
    if let Some(n) = args.get(3) {
        prm.n_seg = n.parse()?;
    }
    let t0 = std::time::Instant::now();
    let m = build_mesh(&p.input(), &prm)?;
    let dt = t0.elapsed();
    let write = |name: &str, header: &str, rows: &mut dyn Iterator<Item = String>| {
        let mut s = String::from(header);
        s.push('\n');
        for r in rows {
            s.push_str(&r);
            s.push('\n');
        }
        std::fs::write(out.join(name), s)
    };
    write(
        "grains.csv",
        "x,y,radius",
        &mut (0..p.len()).map(|g| format!("{:e},{:e},{:e}", p.x[g], p.y[g], p.radius[g])),
    )?;
    write(
        "vertices.csv",
        "x,y",
        &mut m.vxy.iter().map(|[x, y]| format!("{x:e},{y:e}")),
    )?;
    write(
        "vp.csv",
        "v0,v1,v2,region",
        &mut (0..m.n_vp()).map(|i| {
            let t = m.vp_tri[i];
            format!("{},{},{},{}", t[0], t[1], t[2], m.vp_region[i])
        }),
    )?;
    write(
        "solid.csv",
        "v0,v1,v2,grain",
        &mut (0..m.n_solid()).map(|i| {
            let t = m.solid_tri[i];
            format!("{},{},{},{}", t[0], t[1], t[2], m.solid_grain[i])
        }),
    )?;
    write(
        "t2t.csv",
        "vp_a,vp_b,length,edge,omega,aperture",
        &mut (0..m.t2t.vp_a.len()).map(|k| {
            let c = &m.t2t;
            format!(
                "{},{},{:e},{:e},{:e},{:e}",
                c.vp_a[k], c.vp_b[k], c.length[k], c.edge[k], c.omega[k], c.aperture[k]
            )
        }),
    )?;
    let none = |v: u32| if v == porenet::NONE { -1 } else { v as i64 };
    write(
        "s2s.csv",
        "v0,v1,vp_a,vp_b,length,contact",
        &mut (0..m.s2s.contact.len()).map(|k| {
            let c = &m.s2s;
            format!(
                "{},{},{},{},{:e},{}",
                c.v0[k],
                c.v1[k],
                none(c.vp_a[k]),
                none(c.vp_b[k]),
                c.length[k],
                c.contact[k]
            )
        }),
    )?;
    let mut summary = String::new();
    let _ = writeln!(
        summary,
        "{{\"grains\": {}, \"n_seg\": {}, \"vertices\": {}, \"vps\": {}, \"solid_cells\": {}, \"t2t\": {}, \"s2s\": {}, \"contacts\": {}, \"regions\": {}, \"porosity_mesh\": {}, \"build_ms\": {:.3}, \"box\": [{:e}, {:e}, {:e}, {:e}]}}",
        p.len(),
        prm.n_seg,
        m.vxy.len(),
        m.n_vp(),
        m.n_solid(),
        m.t2t.vp_a.len(),
        m.s2s.contact.len(),
        m.contacts.len(),
        m.n_regions,
        m.total_vp_area() / p.walls.area(),
        dt.as_secs_f64() * 1e3,
        p.walls.x_min,
        p.walls.y_min,
        p.walls.x_max,
        p.walls.y_max
    );
    std::fs::write(out.join("summary.json"), &summary)?;
    print!("{summary}");
    Ok(())
}
