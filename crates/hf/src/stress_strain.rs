//! Stress measures of the calibration tests (paper Section 4.1) and the stress–strain record
//! with its peak.

use serde::Serialize;

/// Uniaxial stress on a platen, Pa: `σ = F / (L·t)` with `F` the platen force (N), `L` the
/// platen contact length (m, the specimen width) and `t` the out-of-plane thickness (m).
pub fn uniaxial_stress(force: f64, contact_length: f64, thickness: f64) -> f64 {
    force / (contact_length * thickness)
}

/// Brazilian splitting (indirect tensile) stress, Pa: `σ = 2F / (π·D·t)` with `F` the platen
/// force (N), `D` the disc diameter (m) and `t` the thickness (m) — the elastic solution for a
/// disc under diametral point loads (Hondros), as used for the paper's 8 MPa.
pub fn brazilian_stress(force: f64, diameter: f64, thickness: f64) -> f64 {
    2.0 * force / (std::f64::consts::PI * diameter * thickness)
}

/// One sample of a calibration test.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct Sample {
    /// Mechanical step of the loading stage.
    pub step: u64,
    /// Nominal strain: platen approach / initial specimen height or diameter.
    pub strain: f64,
    /// Platen approach (sum of both platens' displacements), m.
    pub displacement: f64,
    /// Stress measure of the test (compressive positive), Pa; the mean of the two platens.
    pub stress: f64,
    /// Bonds broken so far.
    pub broken_bonds: usize,
}

/// A stress–strain record, appended in time order.
#[derive(Debug, Clone, Default, Serialize, serde::Deserialize)]
pub struct StressStrainCurve {
    /// Samples in time order.
    pub samples: Vec<Sample>,
}

impl StressStrainCurve {
    /// Append a sample.
    pub fn push(&mut self, s: Sample) {
        self.samples.push(s);
    }

    /// The sample of highest stress (the first one on ties), if any.
    pub fn peak(&self) -> Option<Sample> {
        let mut best: Option<Sample> = None;
        for s in &self.samples {
            if best.is_none_or(|b| s.stress > b.stress) {
                best = Some(*s);
            }
        }
        best
    }

    /// Whether the stress has dropped below `fraction` × peak after the peak, with bonds
    /// broken since the peak: a failure, not an elastic rebound while the platens seat (a disc
    /// touches each platen at a single grain at first, and that force can dip).
    pub fn dropped_below(&self, fraction: f64) -> bool {
        match (self.peak(), self.samples.last()) {
            (Some(p), Some(last)) => {
                p.stress > 0.0
                    && last.step > p.step
                    && last.stress < fraction * p.stress
                    && last.broken_bonds > p.broken_bonds
            }
            _ => false,
        }
    }

    /// CSV text `step,strain,displacement_m,stress_pa,broken_bonds`.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("step,strain,displacement_m,stress_pa,broken_bonds\n");
        for s in &self.samples {
            out.push_str(&format!(
                "{},{:e},{:e},{:e},{}\n",
                s.step, s.strain, s.displacement, s.stress, s.broken_bonds
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brazilian_matches_formula() {
        // 2F/(πDt) with F = π/2 N, D = 1 m, t = 1 m gives exactly 1 Pa up to round-off.
        let s = brazilian_stress(std::f64::consts::FRAC_PI_2, 1.0, 1.0);
        assert!((s - 1.0).abs() < 1e-15);
        assert_eq!(uniaxial_stress(10.0, 2.0, 5.0), 1.0);
    }

    #[test]
    fn peak_and_drop() {
        let mut c = StressStrainCurve::default();
        let push = |c: &mut StressStrainCurve, i: u64, stress: f64, broken: usize| {
            c.push(Sample {
                step: i,
                strain: i as f64 * 1e-3,
                displacement: 0.0,
                stress,
                broken_bonds: broken,
            })
        };
        for (i, s) in [1.0, 3.0, 5.0, 4.0].iter().enumerate() {
            push(&mut c, i as u64, *s, 0);
        }
        // An elastic dip with no new broken bond is not a failure.
        push(&mut c, 4, 2.0, 0);
        assert!(!c.dropped_below(0.5));
        push(&mut c, 5, 2.0, 3);
        let p = c.peak().unwrap();
        assert_eq!(p.stress, 5.0);
        assert_eq!(p.step, 2);
        assert!(c.dropped_below(0.5)); // 2 < 0.5·5, with bonds broken after the peak
        assert!(!c.dropped_below(0.3)); // 2 > 0.3·5
    }
}
