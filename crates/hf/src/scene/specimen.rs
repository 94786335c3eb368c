//! `[specimen]`: the specimen's shape, size, grain size range, porosity and seed, or a packing
//! file to start from.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::HfError;

/// Outline of the specimen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// A `width × height` rectangle between four walls (the paper's specimens).
    #[default]
    Box,
    /// A disc of `diameter` (the Brazilian test), cut from a bonded square packing of side
    /// `diameter`.
    Disc,
}

/// `[specimen]` section. Lengths in m.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenSection {
    /// Outline: `"box"` (default) or `"disc"`.
    #[serde(default)]
    pub shape: Shape,
    /// Box width, m (required for `shape = "box"`).
    pub width: Option<f64>,
    /// Box height, m (required for `shape = "box"`).
    pub height: Option<f64>,
    /// Disc diameter, m (required for `shape = "disc"`).
    pub diameter: Option<f64>,
    /// Smallest grain diameter, m (spec §1: 0.7 mm).
    #[serde(default = "default_d_min")]
    pub d_min: f64,
    /// Largest grain diameter, m (spec §1: 1.3 mm).
    #[serde(default = "default_d_max")]
    pub d_max: f64,
    /// Target porosity, a fraction in (0, 1): pore area / specimen area with overlaps counted
    /// once (spec §1: 0.05).
    #[serde(default = "default_porosity")]
    pub porosity: f64,
    /// Seed of the preparation's random number generator.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Optional packing CSV (`x,y,radius` per line) to start from instead of preparing one;
    /// relative paths are resolved against the scene file's directory.
    pub packing: Option<String>,
}

fn default_d_min() -> f64 {
    0.7e-3
}
fn default_d_max() -> f64 {
    1.3e-3
}
fn default_porosity() -> f64 {
    0.05
}
fn default_seed() -> u64 {
    1
}

impl SpecimenSection {
    /// Outer dimensions `(width, height)` of the region the grains are packed in, m. A disc is
    /// packed in its bounding square.
    pub fn extent(&self) -> (f64, f64) {
        match self.shape {
            Shape::Box => (self.width.unwrap_or(0.0), self.height.unwrap_or(0.0)),
            Shape::Disc => {
                let d = self.diameter.unwrap_or(0.0);
                (d, d)
            }
        }
    }

    /// Resolve `packing` against `base_dir` (the scene file's directory).
    pub fn packing_path(&self, base_dir: &Path) -> Option<PathBuf> {
        self.packing.as_ref().map(|p| {
            let p = Path::new(p);
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base_dir.join(p)
            }
        })
    }

    /// Check every value; `base_dir` is used to check that a packing file exists.
    pub fn validate(&self, base_dir: &Path) -> Result<(), HfError> {
        positive_length("specimen.d_min", self.d_min)?;
        positive_length("specimen.d_max", self.d_max)?;
        if self.d_min > self.d_max {
            return Err(HfError::invalid(
                "specimen.d_min",
                self.d_min,
                format!("larger than specimen.d_max = {}", self.d_max),
            ));
        }
        let p = self.porosity;
        if !p.is_finite() || p <= 0.0 || p >= 1.0 {
            let hint = if (1.0..100.0).contains(&p) {
                format!("; it looks like a percentage: write {}", p / 100.0)
            } else {
                String::new()
            };
            return Err(HfError::invalid(
                "specimen.porosity",
                p,
                format!("porosity is a fraction strictly between 0 and 1{hint}"),
            ));
        }
        match self.shape {
            Shape::Box => {
                for (name, v) in [
                    ("specimen.width", self.width),
                    ("specimen.height", self.height),
                ] {
                    let v = v.ok_or_else(|| {
                        HfError::invalid(name, "(missing)", "required for shape = \"box\"")
                    })?;
                    positive_length(name, v)?;
                    if v < self.d_max {
                        return Err(HfError::invalid(
                            name,
                            v,
                            format!(
                                "the box is too small for one grain of diameter specimen.d_max = {}",
                                self.d_max
                            ),
                        ));
                    }
                }
                if let Some(d) = self.diameter {
                    return Err(HfError::invalid(
                        "specimen.diameter",
                        d,
                        "only for shape = \"disc\"; a box takes width and height",
                    ));
                }
            }
            Shape::Disc => {
                let d = self.diameter.ok_or_else(|| {
                    HfError::invalid(
                        "specimen.diameter",
                        "(missing)",
                        "required for shape = \"disc\"",
                    )
                })?;
                positive_length("specimen.diameter", d)?;
                if d < 2.0 * self.d_max {
                    return Err(HfError::invalid(
                        "specimen.diameter",
                        d,
                        format!(
                            "the disc is too small: it must hold at least two grains of diameter specimen.d_max = {}",
                            self.d_max
                        ),
                    ));
                }
                for (name, v) in [
                    ("specimen.width", self.width),
                    ("specimen.height", self.height),
                ] {
                    if let Some(v) = v {
                        return Err(HfError::invalid(
                            name,
                            v,
                            "only for shape = \"box\"; a disc takes diameter",
                        ));
                    }
                }
            }
        }
        if let Some(path) = self.packing_path(base_dir) {
            if let Err(source) = std::fs::metadata(&path) {
                return Err(HfError::PackingRead {
                    given: self.packing.clone().unwrap_or_default(),
                    resolved: path,
                    source,
                });
            }
        }
        Ok(())
    }
}

/// A length must be finite and strictly positive.
pub(crate) fn positive_length(field: &str, v: f64) -> Result<(), HfError> {
    if !v.is_finite() || v <= 0.0 {
        return Err(HfError::invalid(field, v, "must be a positive length in m"));
    }
    Ok(())
}
