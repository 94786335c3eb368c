//! Packings for tests, examples and benchmarks: a CSV reader (`x,y,radius` per line, the format
//! the DEM exports) and seeded synthetic generators (loose random packings, overlapping packings
//! made by crude radius growth, and the edge cases the mesher must survive).
//!
//! The synthetic packings are not mechanically equilibrated: they only need to exercise the
//! geometry (overlaps, triple overlaps, wall cuts, tiny gaps, large size ratios).

use crate::error::MeshError;
use crate::input::{MeshInput, Walls};
use rand::{RngExt, SeedableRng};
use rand_pcg::Pcg64;

/// A set of grains in a box (owned arrays; borrow with [`Packing::input`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Centre x \[m\].
    pub x: Vec<f64>,
    /// Centre y \[m\].
    pub y: Vec<f64>,
    /// Radius \[m\].
    pub radius: Vec<f64>,
    /// Orientation \[rad\].
    pub theta: Vec<f64>,
    /// The box.
    pub walls: Walls,
}

impl Packing {
    /// Borrowed view for the mesher.
    pub fn input(&self) -> MeshInput<'_> {
        MeshInput {
            x: &self.x,
            y: &self.y,
            radius: &self.radius,
            theta: &self.theta,
            walls: self.walls,
        }
    }

    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// `true` if empty.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Largest radius \[m\].
    pub fn r_max(&self) -> f64 {
        self.radius.iter().cloned().fold(0.0, f64::max)
    }

    /// Porosity with overlaps counted once: `1 − Σ clipped-disc area / box area` (exact arcs).
    pub fn porosity(&self) -> Result<f64, MeshError> {
        let a: f64 = crate::build::exact_solid_areas(&self.input())?.iter().sum();
        Ok(1.0 - a / self.walls.area())
    }
}

/// Reads a packing file: `x,y,radius` per line \[m\] (fields separated by commas, semicolons or
/// white space; a non-numeric first line is a header; `#` lines are comments). The DEM's
/// sections are understood: `# box` followed by `xmin,ymin,xmax,ymax` gives the walls (else
/// `walls` must be given), `# bonds` and `# wall_seats` are skipped. Orientations are 0.
pub fn read_packing_csv(
    path: &std::path::Path,
    walls: Option<Walls>,
) -> Result<Packing, MeshError> {
    let err = |reason: String| MeshError::PackingFile {
        path: path.display().to_string(),
        reason,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    let (mut x, mut y, mut radius) = (Vec::new(), Vec::new(), Vec::new());
    let mut bounds: Option<Walls> = None;
    #[derive(PartialEq)]
    enum Sec {
        Grains,
        Box,
        Other,
    }
    let mut sec = Sec::Grains;
    let mut header_allowed = true;
    for (ln, line) in text.lines().enumerate() {
        let l = line.trim();
        if l.is_empty() {
            continue;
        }
        if let Some(head) = l.strip_prefix('#') {
            match head.trim().to_ascii_lowercase().as_str() {
                "box" => sec = Sec::Box,
                "bonds" | "wall_seats" => sec = Sec::Other,
                _ => {}
            }
            continue;
        }
        let f: Vec<&str> = l
            .split(|c: char| c == ',' || c == ';' || c.is_whitespace())
            .filter(|s| !s.is_empty())
            .collect();
        let nums: Result<Vec<f64>, _> = f.iter().map(|s| s.parse::<f64>()).collect();
        match sec {
            Sec::Grains => match nums {
                Ok(v) if v.len() >= 3 => {
                    x.push(v[0]);
                    y.push(v[1]);
                    radius.push(v[2]);
                    header_allowed = false;
                }
                _ if header_allowed => header_allowed = false,
                _ => {
                    return Err(err(format!(
                        "line {}: expected `x,y,radius`, got `{l}`",
                        ln + 1
                    )))
                }
            },
            Sec::Box => match nums {
                Ok(v) if v.len() == 4 => {
                    bounds = Some(Walls {
                        x_min: v[0],
                        y_min: v[1],
                        x_max: v[2],
                        y_max: v[3],
                    })
                }
                Err(_) => {} // the section's header line
                _ => {
                    return Err(err(format!(
                        "line {}: expected `xmin,ymin,xmax,ymax`, got `{l}`",
                        ln + 1
                    )))
                }
            },
            Sec::Other => {}
        }
    }
    let walls = bounds
        .or(walls)
        .ok_or_else(|| err("no `# box` section and no box given".into()))?;
    let n = x.len();
    Ok(Packing {
        x,
        y,
        radius,
        theta: vec![0.0; n],
        walls,
    })
}

/// Writes `x,y,radius` lines with a header.
pub fn write_packing_csv(path: &std::path::Path, p: &Packing) -> std::io::Result<()> {
    use std::fmt::Write;
    let mut s = String::from("x,y,radius\n");
    for i in 0..p.len() {
        let _ = writeln!(s, "{:e},{:e},{:e}", p.x[i], p.y[i], p.radius[i]);
    }
    let w = &p.walls;
    let _ = writeln!(
        s,
        "# box\n{:e},{:e},{:e},{:e}",
        w.x_min, w.y_min, w.x_max, w.y_max
    );
    std::fs::write(path, s)
}

/// Cell grid over grain centres for the generators.
struct Grid {
    x0: f64,
    y0: f64,
    cell: f64,
    nx: usize,
    ny: usize,
    cells: Vec<Vec<u32>>,
}

impl Grid {
    fn new(w: &Walls, cell: f64) -> Self {
        let nx = (((w.x_max - w.x_min) / cell).ceil() as usize).max(1);
        let ny = (((w.y_max - w.y_min) / cell).ceil() as usize).max(1);
        Grid {
            x0: w.x_min,
            y0: w.y_min,
            cell,
            nx,
            ny,
            cells: vec![Vec::new(); nx * ny],
        }
    }
    fn idx(&self, x: f64, y: f64) -> (usize, usize) {
        (
            (((x - self.x0) / self.cell) as usize).min(self.nx - 1),
            (((y - self.y0) / self.cell) as usize).min(self.ny - 1),
        )
    }
    fn insert(&mut self, i: u32, x: f64, y: f64) {
        let (a, b) = self.idx(x, y);
        self.cells[b * self.nx + a].push(i);
    }
    fn near(&self, x: f64, y: f64, reach: usize, out: &mut Vec<u32>) {
        out.clear();
        let (a, b) = self.idx(x, y);
        for j in b.saturating_sub(reach)..(b + reach + 1).min(self.ny) {
            for i in a.saturating_sub(reach)..(a + reach + 1).min(self.nx) {
                out.extend_from_slice(&self.cells[j * self.nx + i]);
            }
        }
    }
}

/// Random sequential placement of non-overlapping grains with diameters uniform in
/// `[d_min, d_max]` until `coverage` (Σ disc area / box area) is reached or placements keep
/// failing. Every pair keeps a gap ≥ `gap` \[m\]; grains may touch walls only if `wall_gap < 0`
/// (then they overlap the wall by up to `−wall_gap`).
pub fn random_loose(
    seed: u64,
    walls: Walls,
    d_min: f64,
    d_max: f64,
    coverage: f64,
    gap: f64,
) -> Packing {
    let mut rng = Pcg64::seed_from_u64(seed);
    let area = walls.area();
    let mut p = Packing {
        x: vec![],
        y: vec![],
        radius: vec![],
        theta: vec![],
        walls,
    };
    let mut grid = Grid::new(&walls, d_max + gap);
    let mut covered = 0.0;
    let mut fails = 0;
    let mut near = Vec::new();
    let reach = 1;
    while covered / area < coverage && fails < 20_000 {
        let r = 0.5 * rng.random_range(d_min..=d_max);
        let lo_x = walls.x_min + r + gap;
        let hi_x = walls.x_max - r - gap;
        let lo_y = walls.y_min + r + gap;
        let hi_y = walls.y_max - r - gap;
        if lo_x >= hi_x || lo_y >= hi_y {
            fails += 1;
            continue;
        }
        let x = rng.random_range(lo_x..hi_x);
        let y = rng.random_range(lo_y..hi_y);
        grid.near(x, y, reach, &mut near);
        let ok = near.iter().all(|&j| {
            let j = j as usize;
            (p.x[j] - x).hypot(p.y[j] - y) >= r + p.radius[j] + gap
        });
        if !ok {
            fails += 1;
            continue;
        }
        fails = 0;
        grid.insert(p.x.len() as u32, x, y);
        p.x.push(x);
        p.y.push(y);
        p.radius.push(r);
        p.theta.push(rng.random_range(0.0..std::f64::consts::TAU));
        covered += std::f64::consts::PI * r * r;
    }
    p
}

/// An overlapping packing: a loose placement, then radii grown step by step with a crude
/// relaxation (pairs overlapping by more than `max_overlap_frac·R_small` are pushed apart, grains
/// overlapping a wall by more than the same are pushed in) until the porosity (overlaps counted
/// once) falls to `porosity`, or `max_iter` growth steps ran. Grains end up overlapping each
/// other and the walls, with triple overlaps.
pub fn grown_overlapping(
    seed: u64,
    walls: Walls,
    d_min: f64,
    d_max: f64,
    porosity: f64,
    max_overlap_frac: f64,
    max_iter: usize,
) -> Result<Packing, MeshError> {
    // Start from smaller grains so that the growth ends near the requested diameter range.
    let mut p = random_loose(seed, walls, 0.8 * d_min, 0.8 * d_max, 0.5, 0.0);
    let mut near = Vec::new();
    for _ in 0..max_iter {
        if p.porosity()? <= porosity {
            break;
        }
        for r in p.radius.iter_mut() {
            *r *= 1.01;
        }
        let r_max = p.r_max();
        for _pass in 0..4 {
            let mut grid = Grid::new(&walls, 2.0 * r_max);
            for i in 0..p.len() {
                grid.insert(i as u32, p.x[i], p.y[i]);
            }
            for i in 0..p.len() {
                grid.near(p.x[i], p.y[i], 1, &mut near);
                for &j in &near {
                    let j = j as usize;
                    if j <= i {
                        continue;
                    }
                    let (dx, dy) = (p.x[j] - p.x[i], p.y[j] - p.y[i]);
                    let d = dx.hypot(dy).max(1e-12);
                    let rs = p.radius[i].min(p.radius[j]);
                    let u = p.radius[i] + p.radius[j] - d;
                    let cap = max_overlap_frac * rs;
                    if u > cap {
                        let s = 0.5 * (u - cap) / d;
                        p.x[i] -= s * dx;
                        p.y[i] -= s * dy;
                        p.x[j] += s * dx;
                        p.y[j] += s * dy;
                    }
                }
                let r = p.radius[i];
                let cap = max_overlap_frac * r;
                p.x[i] = p.x[i].clamp(walls.x_min + r - cap, walls.x_max - r + cap);
                p.y[i] = p.y[i].clamp(walls.y_min + r - cap, walls.y_max - r + cap);
            }
        }
    }
    Ok(p)
}
