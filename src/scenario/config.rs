//! The serde description of a load case: head image, mesh, loads, sensors, thresholds,
//! time window and outputs. `headmodel simulate custom --config FILE.json` reads one;
//! [`ScenarioConfig::nahum`] and [`ScenarioConfig::blast`] are the two ready-made cases.
//!
//! Every quantity is in SI units (m, s, kg, N, Pa), as inside the library; the command line
//! converts its millimetre and millisecond flags once. Unknown keys are rejected, so a typo
//! in a configuration file is an error rather than a silently ignored setting.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::ScenarioError;
use crate::mesh::MeshOptions;

/// Where the head comes from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum HeadSource {
    /// The embedded default head (labels and compartments).
    Default,
    /// A user's label volume (NIfTI, ids of the structure table) and, optionally, its
    /// compartment volume on the same grid (without one, the tentorium is not meshed).
    Files {
        /// Label volume.
        labels: PathBuf,
        /// Compartment volume (0 outside, 1 left and 2 right supratentorial, 3
        /// infratentorial).
        #[serde(default)]
        compartments: Option<PathBuf>,
    },
}

/// The pad law of a rigid impactor: Hunt–Crossley p(g, ġ) = E (g/h)^k max(0, 1 + c ġ) per
/// unit contact area (see `solver::contact::PadLaw`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PadSpec {
    /// Pad modulus E, Pa.
    pub modulus: f64,
    /// Reference thickness h, m.
    pub thickness: f64,
    /// Exponent k ≥ 1.
    pub exponent: f64,
    /// Damping coefficient c ≥ 0, s/m.
    pub damping: f64,
}

/// A load of the case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum LoadSpec {
    /// A rigid impactor with a pad, launched at the head along `direction`; it starts just
    /// touching the scalp at the impact site (the exterior node the line through the head's
    /// mass centre along `direction` meets first, unless `site` is given).
    Impactor {
        /// Mass, kg.
        mass: f64,
        /// Speed, m/s.
        speed: f64,
        /// Direction of travel (RAS, normalised on use).
        direction: [f64; 3],
        /// Pad law (default: the documented Nahum pad).
        #[serde(default)]
        pad: Option<PadSpec>,
        /// Radius of a spherical face, m; `None`: a flat face normal to `direction`.
        #[serde(default)]
        sphere_radius: Option<f64>,
        /// Impact site, m (RAS); default: found along `direction`.
        #[serde(default)]
        site: Option<[f64; 3]>,
    },
    /// A prescribed force history shared by the exterior nodes within `radius` of the
    /// impact site (area-weighted): either a CSV `time [s], fx, fy, fz [N]` or a half-sine
    /// pulse of `peak` N along `direction` lasting `duration` s.
    Force {
        /// A CSV file with columns t, Fx, Fy, Fz (s, N); replaces the half-sine.
        #[serde(default)]
        csv: Option<PathBuf>,
        /// Peak of the half-sine pulse, N.
        #[serde(default)]
        peak: Option<f64>,
        /// Duration of the half-sine pulse, s.
        #[serde(default)]
        duration: Option<f64>,
        /// Direction of the force (RAS); with a CSV it only locates the site.
        direction: [f64; 3],
        /// Patch radius, m.
        radius: f64,
        /// Impact site, m (RAS); default: found along `direction`.
        #[serde(default)]
        site: Option<[f64; 3]>,
    },
    /// A planar incident blast wave travelling along `direction` at `speed`: a Friedlander
    /// history p(τ) = Ps (1 − τ/t⁺) e^(−b τ/t⁺), reaching the head's first exterior point at
    /// t = 0, applied to the facets that face it times `reflection`.
    Blast {
        /// Peak overpressure Ps, Pa.
        peak: f64,
        /// Positive-phase duration t⁺, s.
        duration: f64,
        /// Decay coefficient b.
        decay: f64,
        /// Wave (shock-front) speed, m/s.
        speed: f64,
        /// Direction of travel (RAS).
        direction: [f64; 3],
        /// Reflection factor on the loaded facets (1: the incident pressure itself).
        #[serde(default = "one")]
        reflection: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// A named sensor point, m (RAS).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSpec {
    /// Name (column header of the sensor CSV).
    pub name: String,
    /// Position, m.
    pub position: [f64; 3],
}

/// Injury thresholds (defaults: the paper's 173 kPa, 5 %, 11 kPa).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThresholdSpec {
    /// Pressure threshold, Pa.
    pub pressure: f64,
    /// Maximum principal strain threshold (fraction, 0.05 = 5 %).
    pub strain: f64,
    /// von Mises stress threshold, Pa.
    pub von_mises: f64,
}

impl Default for ThresholdSpec {
    fn default() -> Self {
        Self {
            pressure: 173e3,
            strain: 0.05,
            von_mises: 11e3,
        }
    }
}

/// What to write besides the CSV histories and the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Interval of the CSV rows, s.
    pub interval: f64,
    /// Interval of the VTU frames, s; `None`: no VTU series.
    #[serde(default)]
    pub vtu_interval: Option<f64>,
    /// Draw the PNG figures.
    #[serde(default = "yes")]
    pub plots: bool,
}

fn yes() -> bool {
    true
}

/// A whole load case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Name of the case (folder and report title).
    pub name: String,
    /// The head image.
    pub head: HeadSource,
    /// Mesh options (element size in m, method, merges, …).
    pub mesh: MeshOptions,
    /// The loads.
    pub loads: Vec<LoadSpec>,
    /// Simulated time, s.
    pub end_time: f64,
    /// Selective mass scaling target step, s; `None`: none.
    #[serde(default)]
    pub mass_scaling_dt: Option<f64>,
    /// Re-scale during the run (variable mass scaling, default true): elements whose step
    /// falls below the target as the mesh deforms get mass so that the step stays at the
    /// target ([`crate::solver::MassScaling::variable`]); false: scaled once at set-up,
    /// and the step falls instead.
    #[serde(default = "yes")]
    pub mass_scaling_variable: bool,
    /// Formulation of the quadratic tetrahedra of a mixed mesh (`"composite"`, the
    /// default, `"composite_nodal"`, `"nodal_pressure"`, `"element_pressure"`;
    /// [`crate::solver::Tet10Formulation`]).
    #[serde(default)]
    pub tet10: crate::solver::Tet10Formulation,
    /// Sensors; `None`: the four default sites (frontal, parietal, occipital, posterior
    /// fossa).
    #[serde(default)]
    pub sensors: Option<Vec<SensorSpec>>,
    /// Structure keys of the brain for the injury metrics; `None`: cerebrum, cerebellum and
    /// brain stem.
    #[serde(default)]
    pub brain: Option<Vec<String>>,
    /// Injury thresholds.
    #[serde(default)]
    pub thresholds: ThresholdSpec,
    /// Outputs.
    pub output: OutputSpec,
    /// Worker threads (0: all cores).
    #[serde(default)]
    pub threads: usize,
}

/// The default mass-scaling target of the ready-made cases at element size `h` (m):
/// 0.55 µs at 6 mm, proportional to h (the stable step of a voxel mesh is). At 6 mm this
/// scales only the stiffest small parts (vertebrae, teeth, skull tables) and adds well under
/// 1 % of the head's mass; the run reports the figure and warns above 1 %.
pub fn default_mass_scaling_dt(h: f64) -> f64 {
    0.55e-6 * h / 6e-3
}

/// Direction of the Nahum blow in the head frame: (0, −cos 45°, −sin 45°).
pub const NAHUM_DIRECTION: [f64; 3] = [
    0.0,
    -std::f64::consts::FRAC_1_SQRT_2,
    -std::f64::consts::FRAC_1_SQRT_2,
];

fn positive(name: &str, v: f64, unit: &str) -> Result<(), ScenarioError> {
    if v > 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::InvalidOption {
            name: name.into(),
            reason: format!("{v} {unit} must be finite and > 0"),
        })
    }
}

fn direction(name: &str, d: [f64; 3]) -> Result<(), ScenarioError> {
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if n > 0.0 && n.is_finite() {
        Ok(())
    } else {
        Err(ScenarioError::InvalidOption {
            name: name.into(),
            reason: format!("{d:?} is not a direction"),
        })
    }
}

impl ScenarioConfig {
    /// Nahum experiment 37 reproduced physically: the 5.59 kg impactor at 9.94 m/s with the
    /// documented pad striking the frontal bone along (0, −cos 45°, −sin 45°), free head,
    /// 20 ms, at element size `h` (m), with mass scaling to [`default_mass_scaling_dt`].
    pub fn nahum(h: f64) -> Self {
        Self {
            name: "nahum".into(),
            head: HeadSource::Default,
            mesh: MeshOptions::with_element_size(h),
            loads: vec![LoadSpec::Impactor {
                mass: 5.59,
                speed: 9.94,
                direction: NAHUM_DIRECTION,
                pad: None,
                sphere_radius: None,
                site: None,
            }],
            end_time: 20e-3,
            mass_scaling_dt: Some(default_mass_scaling_dt(h)),
            mass_scaling_variable: true,
            tet10: Default::default(),
            sensors: None,
            brain: None,
            thresholds: ThresholdSpec::default(),
            output: OutputSpec {
                interval: 0.1e-3,
                vtu_interval: Some(1e-3),
                plots: true,
            },
            threads: 0,
        }
    }

    /// The frontal blast: a Friedlander wave Ps 430 kPa, t⁺ 2.08 ms, b 4.31, travelling
    /// posteriorly (−y) at 727 m/s; 5 ms; element size `h` (m).
    pub fn blast(h: f64) -> Self {
        use crate::solver::loads::{
            BLAST_WAVE_SPEED, FRIEDLANDER_DECAY, FRIEDLANDER_DURATION, FRIEDLANDER_PEAK,
        };
        Self {
            name: "blast".into(),
            loads: vec![LoadSpec::Blast {
                peak: FRIEDLANDER_PEAK,
                duration: FRIEDLANDER_DURATION,
                decay: FRIEDLANDER_DECAY,
                speed: BLAST_WAVE_SPEED,
                direction: [0.0, -1.0, 0.0],
                reflection: 1.0,
            }],
            end_time: 5e-3,
            output: OutputSpec {
                interval: 0.025e-3,
                vtu_interval: Some(0.5e-3),
                plots: true,
            },
            ..Self::nahum(h)
        }
    }

    /// Reads a JSON configuration; errors name the file and the offending key.
    pub fn from_json(text: &str, origin: &str) -> Result<Self, ScenarioError> {
        let c: Self = serde_json::from_str(text).map_err(|e| ScenarioError::InvalidOption {
            name: origin.into(),
            reason: e.to_string(),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks every value that can be checked before meshing: times and intervals > 0,
    /// thresholds > 0, directions non-zero, impactor and pad parameters, sensor names unique
    /// and positions finite, at least one load, the mesh options (quadratic tetrahedra,
    /// `mesh.quadratic`, need the tet route).
    pub fn validate(&self) -> Result<(), ScenarioError> {
        positive("end time", self.end_time, "s")?;
        positive("output interval", self.output.interval, "s")?;
        if let Some(v) = self.output.vtu_interval {
            positive("VTU interval", v, "s")?;
        }
        if let Some(dt) = self.mass_scaling_dt {
            positive("mass-scaling target step", dt, "s")?;
        }
        positive("pressure threshold", self.thresholds.pressure, "Pa")?;
        positive("strain threshold", self.thresholds.strain, "")?;
        positive("von Mises threshold", self.thresholds.von_mises, "Pa")?;
        self.mesh
            .validate()
            .map_err(|e| ScenarioError::InvalidOption {
                name: "mesh".into(),
                reason: e.to_string(),
            })?;
        if self.loads.is_empty() {
            return Err(ScenarioError::InvalidOption {
                name: "loads".into(),
                reason: "no load: the head would stay at rest".into(),
            });
        }
        for (i, l) in self.loads.iter().enumerate() {
            let at = |what: &str| format!("loads[{i}].{what}");
            match l {
                LoadSpec::Impactor {
                    mass,
                    speed,
                    direction: d,
                    pad,
                    sphere_radius,
                    site,
                } => {
                    positive(&at("mass"), *mass, "kg")?;
                    positive(&at("speed"), *speed, "m/s")?;
                    direction(&at("direction"), *d)?;
                    if let Some(p) = pad {
                        positive(&at("pad.modulus"), p.modulus, "Pa")?;
                        positive(&at("pad.thickness"), p.thickness, "m")?;
                        if !(p.exponent >= 1.0 && p.exponent.is_finite()) {
                            return Err(ScenarioError::InvalidOption {
                                name: at("pad.exponent"),
                                reason: format!("{} must be finite and ≥ 1", p.exponent),
                            });
                        }
                        if !(p.damping >= 0.0 && p.damping.is_finite()) {
                            return Err(ScenarioError::InvalidOption {
                                name: at("pad.damping"),
                                reason: format!("{} s/m must be finite and ≥ 0", p.damping),
                            });
                        }
                    }
                    if let Some(r) = sphere_radius {
                        positive(&at("sphere_radius"), *r, "m")?;
                    }
                    finite_point(&at("site"), *site)?;
                }
                LoadSpec::Force {
                    csv,
                    peak,
                    duration,
                    direction: d,
                    radius,
                    site,
                } => {
                    direction(&at("direction"), *d)?;
                    positive(&at("radius"), *radius, "m")?;
                    finite_point(&at("site"), *site)?;
                    match (csv, peak, duration) {
                        (Some(_), None, None) => {}
                        (None, Some(p), Some(t)) => {
                            positive(&at("peak"), *p, "N")?;
                            positive(&at("duration"), *t, "s")?;
                        }
                        _ => {
                            return Err(ScenarioError::InvalidOption {
                                name: at("csv"),
                                reason: "give either a CSV file or a half-sine peak and duration"
                                    .into(),
                            })
                        }
                    }
                }
                LoadSpec::Blast {
                    peak,
                    duration,
                    decay,
                    speed,
                    direction: d,
                    reflection,
                } => {
                    positive(&at("peak"), *peak, "Pa")?;
                    positive(&at("duration"), *duration, "s")?;
                    positive(&at("speed"), *speed, "m/s")?;
                    direction(&at("direction"), *d)?;
                    if !(*decay >= 0.0 && decay.is_finite()) {
                        return Err(ScenarioError::InvalidOption {
                            name: at("decay"),
                            reason: format!("{decay} must be finite and ≥ 0"),
                        });
                    }
                    if !reflection.is_finite() {
                        return Err(ScenarioError::InvalidOption {
                            name: at("reflection"),
                            reason: format!("{reflection} is not finite"),
                        });
                    }
                }
            }
        }
        if let Some(s) = &self.sensors {
            for (i, a) in s.iter().enumerate() {
                if a.name.trim().is_empty() {
                    return Err(ScenarioError::InvalidOption {
                        name: format!("sensors[{i}].name"),
                        reason: "empty".into(),
                    });
                }
                finite_point(&format!("sensors[{i}].position"), Some(a.position))?;
                if s[..i].iter().any(|b| b.name == a.name) {
                    return Err(ScenarioError::InvalidOption {
                        name: format!("sensors[{i}].name"),
                        reason: format!("'{}' is used twice", a.name),
                    });
                }
            }
        }
        if let Some(b) = &self.brain {
            if b.is_empty() {
                return Err(ScenarioError::InvalidOption {
                    name: "brain".into(),
                    reason: "no structure".into(),
                });
            }
        }
        Ok(())
    }
}

fn finite_point(name: &str, p: Option<[f64; 3]>) -> Result<(), ScenarioError> {
    match p {
        Some(p) if !p.iter().all(|c| c.is_finite()) => Err(ScenarioError::InvalidOption {
            name: name.into(),
            reason: format!("{p:?} is not finite"),
        }),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_round_trip() {
        for c in [ScenarioConfig::nahum(6e-3), ScenarioConfig::blast(6e-3)] {
            c.validate().unwrap();
            let text = serde_json::to_string_pretty(&c).unwrap();
            assert_eq!(ScenarioConfig::from_json(&text, "x.json").unwrap(), c);
        }
    }

    #[test]
    fn bad_values_are_named() {
        let mut c = ScenarioConfig::nahum(6e-3);
        c.end_time = 0.0;
        assert!(c.validate().unwrap_err().to_string().contains("end time"));
        let mut c = ScenarioConfig::nahum(6e-3);
        c.thresholds.pressure = -1.0;
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("pressure threshold"));
        let mut c = ScenarioConfig::blast(6e-3);
        if let LoadSpec::Blast { direction, .. } = &mut c.loads[0] {
            *direction = [0.0; 3];
        }
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("loads[0].direction"));
        let mut c = ScenarioConfig::nahum(6e-3);
        c.sensors = Some(vec![
            SensorSpec {
                name: "a".into(),
                position: [0.0; 3],
            },
            SensorSpec {
                name: "a".into(),
                position: [0.0; 3],
            },
        ]);
        assert!(c.validate().unwrap_err().to_string().contains("used twice"));
        // Quadratic tetrahedra run (on the tet route); on the hex route they are refused
        // by the mesh options, named.
        let mut c = ScenarioConfig::nahum(6e-3);
        c.mesh.quadratic = vec!["paper".into()];
        let e = c.validate().unwrap_err().to_string();
        assert!(e.contains("mesh") && e.contains("quadratic"), "{e}");
        c.mesh.method = crate::mesh::MeshMethod::Tet;
        c.validate().unwrap();
        let text = serde_json::to_string(&ScenarioConfig::nahum(6e-3))
            .unwrap()
            .replace("\"end_time\"", "\"end_tme\"");
        let e = ScenarioConfig::from_json(&text, "my.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("my.json") && e.contains("end_tme"), "{e}");
    }
}
