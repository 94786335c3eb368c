//! Packing CSV export and import.
//!
//! Format (text, SI units, one record per line):
//!
//! ```text
//! # porefrac packing            <- lines starting with '#' are comments, except section heads
//! x,y,radius                    <- optional header line
//! 0.0012,0.0031,0.00051         <- one grain per line: centre x, centre y, radius [m]
//! ...
//! # box                         <- optional: the specimen box
//! 0,0,0.03,0.03                 <- xmin,ymin,xmax,ymax [m]
//! # bonds                       <- optional: bonded pairs
//! i,j,u0                        <- optional header
//! 0,17,6.1e-5                   <- grain indices (0-based, file order) and U0 [m]
//! # wall_seats                  <- optional: grain–wall contacts seated at bonding
//! i,side,u0                     <- optional header; side = left|right|bottom|top
//! 3,bottom,5.2e-5
//! ```
//!
//! Fields may be separated by commas, semicolons or white space, so plain `x y r` files from other
//! codes load. A malformed line is an error naming its line number and content.

use crate::error::DemError;
use crate::material::Material;
use crate::particles::Particles;
use crate::walls::{Wall, WallSide};
use crate::world::World;
use std::fmt::Write as _;
use std::path::Path;

/// A bonded pair in a packing file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PackedBond {
    /// First grain index.
    pub i: usize,
    /// Second grain index.
    pub j: usize,
    /// Overlap at bonding \[m\].
    pub u0: f64,
}

/// A grain–wall contact seated at bonding (its `U0`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallSeat {
    /// Grain index.
    pub particle: usize,
    /// Which wall.
    pub side: WallSide,
    /// Wall overlap at bonding \[m\].
    pub u0: f64,
}

/// Grain positions and radii, optionally with the box, bonds and wall seats.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Packing {
    /// Centre x \[m\].
    pub x: Vec<f64>,
    /// Centre y \[m\].
    pub y: Vec<f64>,
    /// Radius \[m\].
    pub radius: Vec<f64>,
    /// `[xmin, ymin, xmax, ymax]` \[m\] if known.
    pub bounds: Option<[f64; 4]>,
    /// Bonded pairs.
    pub bonds: Vec<PackedBond>,
    /// Wall seats.
    pub wall_seats: Vec<WallSeat>,
}

#[derive(Clone, Copy, PartialEq)]
enum Section {
    Grains,
    Box,
    Bonds,
    WallSeats,
}

fn fields(line: &str) -> Vec<&str> {
    line.split(|c: char| c == ',' || c == ';' || c.is_whitespace())
        .filter(|s| !s.is_empty())
        .collect()
}

impl Packing {
    /// Number of grains.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// True if there are no grains.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Parses the CSV text described in the module documentation.
    pub fn parse_csv(text: &str) -> Result<Self, DemError> {
        let mut p = Packing::default();
        let mut section = Section::Grains;
        let mut header_allowed = true;
        for (k, raw) in text.lines().enumerate() {
            let line_no = k + 1;
            let line = raw.trim();
            let err = |reason: &str| DemError::Csv {
                line: line_no,
                content: raw.to_string(),
                reason: reason.to_string(),
            };
            if line.is_empty() {
                continue;
            }
            if let Some(rest) = line.strip_prefix('#') {
                let head = rest.trim().to_ascii_lowercase();
                let new = match head.as_str() {
                    "box" => Some(Section::Box),
                    "bonds" => Some(Section::Bonds),
                    "wall_seats" => Some(Section::WallSeats),
                    "grains" | "particles" => Some(Section::Grains),
                    _ => None,
                };
                if let Some(s) = new {
                    section = s;
                    header_allowed = true;
                }
                continue;
            }
            let f = fields(line);
            // A header is a first line of a section with a field that is not a number.
            let is_header = f.iter().any(|s| s.parse::<f64>().is_err());
            let num = |s: &str, what: &str| -> Result<f64, DemError> {
                let v: f64 = s
                    .parse()
                    .map_err(|_| err(&format!("{what} {s:?} is not a number")))?;
                if !v.is_finite() {
                    return Err(err(&format!("{what} {s:?} is not finite")));
                }
                Ok(v)
            };
            let idx = |s: &str, what: &str| -> Result<usize, DemError> {
                s.parse::<usize>()
                    .map_err(|_| err(&format!("{what} {s:?} is not a grain index")))
            };
            match section {
                Section::Grains => {
                    if header_allowed && is_header && p.x.is_empty() {
                        header_allowed = false;
                        continue;
                    }
                    header_allowed = false;
                    if f.len() != 3 {
                        return Err(err(&format!(
                            "expected 3 fields x,y,radius, found {}",
                            f.len()
                        )));
                    }
                    let x = num(f[0], "x")?;
                    let y = num(f[1], "y")?;
                    let r = num(f[2], "radius")?;
                    if r <= 0.0 {
                        return Err(err(&format!("radius {r} must be positive")));
                    }
                    p.x.push(x);
                    p.y.push(y);
                    p.radius.push(r);
                }
                Section::Box => {
                    if header_allowed && is_header {
                        header_allowed = false;
                        continue;
                    }
                    header_allowed = false;
                    if f.len() != 4 {
                        return Err(err("expected 4 fields xmin,ymin,xmax,ymax"));
                    }
                    if p.bounds.is_some() {
                        return Err(err("a second box line"));
                    }
                    let b = [
                        num(f[0], "xmin")?,
                        num(f[1], "ymin")?,
                        num(f[2], "xmax")?,
                        num(f[3], "ymax")?,
                    ];
                    if b[0] >= b[2] || b[1] >= b[3] {
                        return Err(err("box must have xmin < xmax and ymin < ymax"));
                    }
                    p.bounds = Some(b);
                }
                Section::Bonds => {
                    if header_allowed && is_header {
                        header_allowed = false;
                        continue;
                    }
                    header_allowed = false;
                    if f.len() != 3 {
                        return Err(err(&format!("expected 3 fields i,j,u0, found {}", f.len())));
                    }
                    let i = idx(f[0], "i")?;
                    let j = idx(f[1], "j")?;
                    let u0 = num(f[2], "u0")?;
                    if u0 < 0.0 {
                        return Err(err(&format!("u0 {u0} must be non-negative")));
                    }
                    if i == j {
                        return Err(err("a grain cannot bond to itself"));
                    }
                    p.bonds.push(PackedBond { i, j, u0 });
                }
                Section::WallSeats => {
                    if header_allowed && f.first().is_some_and(|s| s.parse::<usize>().is_err()) {
                        header_allowed = false;
                        continue;
                    }
                    header_allowed = false;
                    if f.len() != 3 {
                        return Err(err(&format!(
                            "expected 3 fields i,side,u0, found {}",
                            f.len()
                        )));
                    }
                    let particle = idx(f[0], "i")?;
                    let side =
                        WallSide::from_name(&f[1].to_ascii_lowercase()).ok_or_else(|| {
                            err(&format!("side {:?} is not left/right/bottom/top", f[1]))
                        })?;
                    let u0 = num(f[2], "u0")?;
                    if u0 < 0.0 {
                        return Err(err(&format!("u0 {u0} must be non-negative")));
                    }
                    p.wall_seats.push(WallSeat { particle, side, u0 });
                }
            }
        }
        p.check_indices()?;
        Ok(p)
    }

    fn check_indices(&self) -> Result<(), DemError> {
        let n = self.len();
        for b in &self.bonds {
            for (name, v) in [("bond i", b.i), ("bond j", b.j)] {
                if v >= n {
                    return Err(DemError::IndexOutOfRange {
                        field: name.into(),
                        value: v,
                        count: n,
                    });
                }
            }
        }
        for s in &self.wall_seats {
            if s.particle >= n {
                return Err(DemError::IndexOutOfRange {
                    field: "wall seat i".into(),
                    value: s.particle,
                    count: n,
                });
            }
        }
        Ok(())
    }

    /// Reads a packing file.
    pub fn read_csv(path: impl AsRef<Path>) -> Result<Self, DemError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| DemError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::parse_csv(&text)
    }

    /// The CSV text (full `f64` precision, so a round trip is exact).
    pub fn to_csv_string(&self) -> String {
        let mut s = String::with_capacity(64 * (self.len() + self.bonds.len()));
        let _ = writeln!(s, "# porefrac packing: {} grains, SI units (m)", self.len());
        s.push_str("x,y,radius\n");
        for i in 0..self.len() {
            let _ = writeln!(s, "{:?},{:?},{:?}", self.x[i], self.y[i], self.radius[i]);
        }
        if let Some(b) = self.bounds {
            s.push_str("# box\nxmin,ymin,xmax,ymax\n");
            let _ = writeln!(s, "{:?},{:?},{:?},{:?}", b[0], b[1], b[2], b[3]);
        }
        if !self.bonds.is_empty() {
            s.push_str("# bonds\ni,j,u0\n");
            for b in &self.bonds {
                let _ = writeln!(s, "{},{},{:?}", b.i, b.j, b.u0);
            }
        }
        if !self.wall_seats.is_empty() {
            s.push_str("# wall_seats\ni,side,u0\n");
            for w in &self.wall_seats {
                let _ = writeln!(s, "{},{},{:?}", w.particle, w.side.name(), w.u0);
            }
        }
        s
    }

    /// Writes the packing file.
    pub fn write_csv(&self, path: impl AsRef<Path>) -> Result<(), DemError> {
        let path = path.as_ref();
        std::fs::write(path, self.to_csv_string()).map_err(|e| DemError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }
}

impl World {
    /// Builds a world from a packing: grains at rest, the packing's bonds (intact, force-free at
    /// their `U0`) and wall seats. Walls are given by the caller (see [`Wall::box_walls`]).
    pub fn from_packing(
        packing: &Packing,
        material: Material,
        walls: Vec<Wall>,
    ) -> Result<Self, DemError> {
        let particles = Particles::new(
            packing.x.clone(),
            packing.y.clone(),
            packing.radius.clone(),
            &material,
        )?;
        let mut world = World::new(particles, material, walls)?;
        let bonds: Vec<(usize, usize, f64)> =
            packing.bonds.iter().map(|b| (b.i, b.j, b.u0)).collect();
        if !bonds.is_empty() {
            world.add_bonds(&bonds)?;
        }
        for s in &packing.wall_seats {
            world.set_wall_seat(s.particle, s.side, s.u0)?;
        }
        Ok(world)
    }

    /// The packing of the current state: positions, radii, the box (if four walls), every bond
    /// still intact (broken ones are left out: a packing is a fresh specimen) and wall seats.
    pub fn to_packing(&self) -> Packing {
        let p = &self.particles;
        let bonds = self
            .bonds()
            .into_iter()
            .filter(|b| !b.broken)
            .map(|b| PackedBond {
                i: b.i,
                j: b.j,
                u0: b.u0,
            })
            .collect();
        let mut wall_seats = Vec::new();
        for w in &self.walls {
            for (i, &u0) in w.u0.iter().enumerate() {
                if u0 > 0.0 {
                    wall_seats.push(WallSeat {
                        particle: i,
                        side: w.side,
                        u0,
                    });
                }
            }
        }
        wall_seats.sort_by_key(|s| (s.particle, s.side));
        Packing {
            x: p.x.clone(),
            y: p.y.clone(),
            radius: p.radius.clone(),
            bounds: self.wall_box(),
            bonds,
            wall_seats,
        }
    }
}
