//! Scene files: TOML, parsed strictly (unknown keys are errors naming the key and its table),
//! then validated (bad values are errors naming the field and the value).
//!
//! A scene is one table per concern. Present now: `[specimen]`, `[material]`, `[walls]`,
//! `[run]` and, for calibration tests, `[loading]`. The coupled model (issue 6) adds sibling
//! sections — `fluid`, `gas`, `network`, `heat`, `injection`, `initial`, `time`, `output`,
//! `checkpoint`, `physics` — as new optional fields of [`Scene`]; until they exist such a table
//! is rejected as an unknown key rather than silently ignored.

mod fluid;
mod initial;
mod injection;
mod loading;
mod material;
mod network;
mod permeability;
mod physics;
mod run;
mod specimen;
mod time;
mod walls;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use fluid::FluidSection;
pub use initial::InitialSection;
pub use injection::InjectionSection;
pub use loading::{LoadingKind, LoadingSection};
pub use material::MaterialSection;
pub use network::{ForceRule, NetworkSection};
pub use permeability::PermeabilitySection;
pub use physics::{HeatScheme, PhysicsSection};
pub use run::RunSection;
pub use specimen::{Shape, SpecimenSection};
pub use time::{FlowScheme, LinearSolverChoice, TimeSection};
pub use walls::{WallMode, WallsSection};

use crate::error::HfError;

/// The reference scene (spec §6), embedded in the binary so `porefrac run` works anywhere.
pub const REFERENCE_SCENE: &str = include_str!("../../../../examples/reference.toml");

/// A parsed and validated scene.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Free-text title, shown in summaries.
    #[serde(default)]
    pub title: Option<String>,
    /// `[specimen]`.
    pub specimen: SpecimenSection,
    /// `[material]` (defaults: Table 1).
    #[serde(default)]
    pub material: MaterialSection,
    /// `[walls]` (defaults: bottom fixed, the others servo; no confinement).
    #[serde(default)]
    pub walls: WallsSection,
    /// `[run]`.
    #[serde(default)]
    pub run: RunSection,
    /// `[loading]`, only in calibration scenes.
    #[serde(default)]
    pub loading: Option<LoadingSection>,
    /// `[fluid]` (defaults: Table 1 viscosities).
    #[serde(default)]
    pub fluid: FluidSection,
    /// `[network]` (defaults: Table 1 aperture laws, `n_seg = 16`).
    #[serde(default)]
    pub network: NetworkSection,
    /// `[permeability]`, only in a rigid permeability test (Eq. 55).
    #[serde(default)]
    pub permeability: Option<PermeabilitySection>,
    /// `[injection]`: a hydraulic-fracturing run (without it, mechanics only).
    #[serde(default)]
    pub injection: Option<InjectionSection>,
    /// `[initial]` pore fluid and temperatures (used with `[injection]`).
    #[serde(default)]
    pub initial: Option<InitialSection>,
    /// `[time]` flow scheme and step policy.
    #[serde(default)]
    pub time: TimeSection,
    /// `[physics]` switches.
    #[serde(default)]
    pub physics: PhysicsSection,
    /// Directory that relative paths in the scene are resolved against (the scene file's
    /// directory; the current directory for the embedded reference). Not a TOML key.
    #[serde(skip)]
    pub base_dir: PathBuf,
}

impl Scene {
    /// The initial pore pressure of an injection run \[Pa\] (`initial.pore_pressure`, default
    /// 15 MPa as in spec §6).
    pub fn initial_pore_pressure(&self) -> f64 {
        self.initial.as_ref().map_or(15e6, |i| i.pore_pressure)
    }

    /// Whether the pore fluid loads the walls, so that `p1`, `p2` are total stresses: an
    /// injection scene with `walls.total_stress` (the default).
    pub fn walls_take_fluid_load(&self) -> bool {
        self.injection.is_some() && self.walls.total_stress
    }

    /// The stress the grains carry before the fluid enters for a total confinement `p` \[Pa\]:
    /// `p − initial pore pressure` when the walls take the fluid load (a drained start in
    /// equilibrium), else `p`.
    pub fn dry_confinement(&self, p: f64) -> f64 {
        if self.walls_take_fluid_load() {
            p - self.initial_pore_pressure()
        } else {
            p
        }
    }

    /// Read, parse and validate a scene file.
    pub fn from_file(path: &Path) -> Result<Scene, HfError> {
        let text = std::fs::read_to_string(path).map_err(|source| HfError::SceneRead {
            path: path.to_path_buf(),
            source,
        })?;
        let base = path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let base = if base.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            base
        };
        Scene::from_toml(&text, &path.display().to_string(), &base)
    }

    /// The embedded reference scene (spec §6).
    pub fn reference() -> Result<Scene, HfError> {
        Scene::from_toml(REFERENCE_SCENE, "<embedded reference.toml>", Path::new("."))
    }

    /// Parse and validate scene text. `origin` names the source in error messages; `base_dir`
    /// resolves relative paths.
    pub fn from_toml(text: &str, origin: &str, base_dir: &Path) -> Result<Scene, HfError> {
        let syntax = |field: String, e: toml::de::Error| HfError::SceneSyntax {
            origin: origin.to_string(),
            field,
            message: e.message().to_string(),
            line: e.span().map(|s| line_of(text, s.start)),
        };
        let de = toml::Deserializer::parse(text).map_err(|e| syntax(".".to_string(), e))?;
        let mut scene: Scene = serde_path_to_error::deserialize(de).map_err(|e| {
            let field = e.path().to_string();
            syntax(field, e.into_inner())
        })?;
        scene.base_dir = base_dir.to_path_buf();
        scene.validate()?;
        Ok(scene)
    }

    /// Check every section and the rules that span sections.
    pub fn validate(&self) -> Result<(), HfError> {
        self.specimen.validate(&self.base_dir)?;
        self.material.validate()?;
        self.walls.validate(self.loading.is_some())?;
        self.run.validate()?;
        self.fluid.validate()?;
        self.network.validate()?;
        self.time.validate()?;
        self.physics.validate()?;
        if let Some(i) = &self.initial {
            i.validate()?;
        }
        if let Some(inj) = &self.injection {
            inj.validate(self.specimen.extent().0)?;
            let p0 = self.initial_pore_pressure();
            if inj.pressure <= p0 {
                return Err(HfError::invalid(
                    "injection.pressure",
                    inj.pressure,
                    format!("must exceed the initial pore pressure initial.pore_pressure = {p0}"),
                ));
            }
            if self.loading.is_some() || self.permeability.is_some() {
                return Err(HfError::invalid(
                    "injection",
                    "(section present)",
                    "an injection run cannot share a scene with [loading] or [permeability]",
                ));
            }
            for (f, m) in self.walls.modes() {
                if m == WallMode::Free {
                    return Err(HfError::invalid(
                        f,
                        "\"free\"",
                        "an injection run needs all four walls (the pore mesh is bounded by them)",
                    ));
                }
            }
            if self.walls.total_stress {
                for (f, m) in self.walls.modes() {
                    let p = if f == "walls.left" || f == "walls.right" {
                        ("walls.p1", self.walls.p1)
                    } else {
                        ("walls.p2", self.walls.p2)
                    };
                    if m == WallMode::Servo && p.1 <= p0 {
                        return Err(HfError::invalid(
                            "initial.pore_pressure",
                            p0,
                            format!(
                                "must be below the total confinement {} = {} Pa of the servo \
                                 {f}: the grains would carry zero or tensile effective stress \
                                 (walls.total_stress = true)",
                                p.0, p.1
                            ),
                        ));
                    }
                }
            }
        }
        if let Some(p) = &self.permeability {
            p.validate()?;
            if self.loading.is_some() {
                return Err(HfError::invalid(
                    "permeability",
                    "(section present)",
                    "a permeability test and a [loading] test cannot share a scene",
                ));
            }
            if self.specimen.shape != Shape::Box {
                return Err(HfError::invalid(
                    "specimen.shape",
                    "\"disc\"",
                    "a permeability test needs shape = \"box\" (flow between top and bottom walls)",
                ));
            }
            for (f, m) in self.walls.modes() {
                if m == WallMode::Free {
                    return Err(HfError::invalid(
                        f,
                        "\"free\"",
                        "a permeability test needs all four walls (sides zero-flux, top and bottom reservoirs)",
                    ));
                }
            }
        }
        if let Some(l) = &self.loading {
            l.validate()?;
            let want = match l.kind {
                LoadingKind::Uniaxial => Shape::Box,
                LoadingKind::Brazilian => Shape::Disc,
            };
            if self.specimen.shape != want {
                return Err(HfError::invalid(
                    "loading.kind",
                    format!("{:?}", l.kind).to_lowercase(),
                    format!(
                        "needs specimen.shape = \"{}\"",
                        format!("{want:?}").to_lowercase()
                    ),
                ));
            }
        }
        if self.specimen.shape == Shape::Disc {
            for (f, m) in [
                ("walls.left", self.walls.left),
                ("walls.right", self.walls.right),
            ] {
                if m != WallMode::Free {
                    return Err(HfError::invalid(
                        f,
                        format!("\"{}\"", format!("{m:?}").to_lowercase()),
                        "a disc has no side walls: write \"free\"",
                    ));
                }
            }
        }
        if self.loading.is_none() && self.specimen.shape == Shape::Disc {
            return Err(HfError::invalid(
                "specimen.shape",
                "\"disc\"",
                "a disc has no walls to confine it: it needs a [loading] section with kind = \"brazilian\"",
            ));
        }
        Ok(())
    }
}

/// 1-based line number of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}
