//! Injury metrics, sensors and head kinematics on top of the explicit solver (issue 6).
//!
//! - [`metrics`]: per-element pressure, von Mises stress, maximum principal strain
//!   (Green–Lagrange by default, logarithmic as an option) and maximum principal strain
//!   rate, from the solver's stress and nodal fields.
//! - [`tracker`]: [`InjuryTracker`] over a selection of elements (the brain by default):
//!   running maxima, cumulative injured volume per criterion, CSDM, 95th-percentile MPS,
//!   coup and contrecoup pressure; its state is serde.
//! - [`sensors`]: named pressure sensors located in the brain elements, with the Nahum
//!   transducer sites of the default head.
//! - [`kinematics`]: skull centre-of-mass position, velocity and acceleration; HIC15/HIC36.
//!
//! Units are SI (m, kg, s, Pa); element indices are the solver's global solid indices
//! (hexahedra 0…nh−1, then tetrahedra nh…nh+nt−1), which for a mesh converted by
//! [`crate::solver::from_mesh()`] are the mesher's element indices.
//!
//! Typical use on a head converted by [`crate::solver::from_mesh()`] (`structure` is the
//! mesher's [`crate::mesh::Mesh::structure`]), sampling every 10 solver steps:
//!
//! ```no_run
//! # use headmodel::injury::*;
//! # fn demo(model: &headmodel::solver::Model, structure: &[u8],
//! #         state: &mut headmodel::solver::SolverState, scratch: &mut headmodel::solver::Scratch)
//! #         -> Result<(), Box<dyn std::error::Error>> {
//! let table = headmodel::anatomy::StructureTable::default_table();
//! let selection = Selection::brain(structure, &table)?;
//! let sensors = SensorSet::locate(default_sensors(), model.mesh(), &selection)?;
//! let mut tracker = InjuryTracker::new(model, selection, TrackerOptions::default())?;
//! let mut skull = SkullKinematics::skull(model, structure, &table)?;
//! let (mut t, mut a_g) = (Vec::new(), Vec::new());
//! for _ in 0..100 {
//!     model.run(state, scratch, 10, |_t, _f| { /* loads */ })?;
//!     tracker.update(model, state, scratch)?;
//!     let p = sensors.pressures(&tracker)?; // Pa, in the order of `sensors.names()`
//!     let s = skull.sample(model, state)?;
//!     if let Some(a) = s.acceleration_g() {
//!         t.push(s.acceleration_time);
//!         a_g.push(a);
//!     }
//! }
//! let summary = tracker.summary();
//! println!("{:.2} % of the brain above 173 kPa", summary.pressure.percent);
//! let hic = hic15(&t, &a_g)?;
//! let map = tracker.element_field(Field::Injured(Criterion::Strain), 0.0); // for the VTU
//! # Ok(()) }
//! ```

pub mod kinematics;
pub mod metrics;
pub mod sensors;
pub mod tracker;

pub use kinematics::{hic, hic15, hic36, Hic, SkullKinematics, SkullSample};
pub use metrics::{ElementMetrics, StrainMeasure};
pub use sensors::{default_sensors, LocatedSensor, Sensor, SensorSet};
pub use tracker::{
    Criterion, ElementRecord, Field, InjuredVolume, InjuryState, InjurySummary, InjuryTracker,
    PeakEvent, PressureCriterion, Selection, Thresholds, TrackerOptions,
};

/// Errors of the injury module; each names the value, sensor, structure or element.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InjuryError {
    /// A threshold is ≤ 0 or not finite.
    #[error("injury threshold {name} = {value}: must be finite and > 0")]
    InvalidThreshold {
        /// The threshold (`pressure`, `strain`, `von_mises`).
        name: &'static str,
        /// The value given (SI: Pa or dimensionless).
        value: f64,
    },
    /// A parameter is out of range.
    #[error("{name} = {value}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// What is expected.
        reason: String,
    },
    /// A structure key is not in the structure table.
    #[error(
        "unknown structure key \"{key}\" in the injury selection (not in the structure table)"
    )]
    UnknownStructure {
        /// The key.
        key: String,
    },
    /// The selection holds no element.
    #[error("empty injury selection: {0}")]
    EmptySelection(String),
    /// Array sizes do not match the model (or a state from another model).
    #[error("{what}: {reason}")]
    Mismatch {
        /// The array or state.
        what: String,
        /// What does not match.
        reason: String,
    },
    /// Samples must come in time order.
    #[error("sample at t = {time} s does not follow the previous sample at t = {previous} s")]
    TimeNotIncreasing {
        /// The new sample's time (s).
        time: f64,
        /// The previous sample's time (s).
        previous: f64,
    },
    /// An element of the selection is inverted (det F ≤ 0).
    #[error("element {element} inverted (det F = {jacobian}) at t = {time} s")]
    InvertedElement {
        /// Global solid element index.
        element: usize,
        /// det F.
        jacobian: f64,
        /// Sample time (s).
        time: f64,
    },
    /// A metric is not finite.
    #[error("element {element}: non-finite {quantity} at t = {time} s")]
    NonFinite {
        /// Global solid element index (or sample index for histories).
        element: usize,
        /// Which quantity.
        quantity: &'static str,
        /// Sample time (s).
        time: f64,
    },
    /// A sensor point does not lie in an element of the selection.
    #[error("sensor {name} at ({:.2}, {:.2}, {:.2}) mm: {reason}", point_mm[0], point_mm[1], point_mm[2])]
    SensorOutside {
        /// The sensor's name.
        name: String,
        /// Its position (mm, RAS).
        point_mm: [f64; 3],
        /// Why it cannot be used.
        reason: String,
    },
    /// A sensor name is empty, repeated or unknown.
    #[error("sensor \"{name}\": {reason}")]
    BadSensor {
        /// The name.
        name: String,
        /// What is wrong.
        reason: String,
    },
    /// A sampled history (time, value) is malformed.
    #[error("{what}, sample {index}: {reason}")]
    BadHistory {
        /// The history (e.g. `acceleration history`).
        what: String,
        /// The sample index.
        index: usize,
        /// What is wrong.
        reason: String,
    },
}
