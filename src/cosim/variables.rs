//! The co-simulation variable table: the single source of truth for the FMU's variables
//! (modelDescription.xml, the C ABI's value references and the documentation are all
//! generated from [`VARIABLES`]).
//!
//! Value references are unique across all types (FMI 2.0 only requires uniqueness per
//! type). Parameters are `fixed` (set before fmi2ExitInitializationMode), inputs and
//! outputs `continuous` (Real) or `discrete` (Integer). Lengths are in metres, times in
//! seconds, forces in newtons, pressures in pascals.

/// FMI 2.0 scalar variable type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    /// fmi2Real (f64).
    Real,
    /// fmi2Integer (i32).
    Integer,
    /// fmi2Boolean.
    Boolean,
    /// fmi2String (UTF-8).
    String,
}

impl VarType {
    /// The element name in modelDescription.xml (`Real`, `Integer`, `Boolean`, `String`).
    pub fn xml_name(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

/// FMI 2.0 causality.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// Set by the master before initialisation.
    Parameter,
    /// Set by the master at communication points.
    Input,
    /// Computed by the FMU.
    Output,
}

impl Causality {
    /// The attribute value in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// FMI 2.0 variability.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Constant after initialisation.
    Fixed,
    /// Changes only at communication points (non-Real).
    Discrete,
    /// Changes continuously (Real).
    Continuous,
}

impl Variability {
    /// The attribute value in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// FMI 2.0 `initial` attribute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Initial {
    /// The start value is the value (parameters, inputs).
    Exact,
    /// Computed by the FMU (outputs); no start value.
    Calculated,
}

impl Initial {
    /// The attribute value in modelDescription.xml.
    pub fn xml_name(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Calculated => "calculated",
        }
    }
}

/// A start value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Start {
    /// No start value (calculated outputs).
    None,
    /// Real start value.
    Real(f64),
    /// Integer start value.
    Integer(i32),
    /// Boolean start value.
    Boolean(bool),
    /// String start value.
    String(&'static str),
}

/// One scalar variable of the FMU.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Variable {
    /// Structured name (`head.acceleration.x`).
    pub name: &'static str,
    /// Value reference (unique in the table).
    pub vr: u32,
    /// Type.
    pub ty: VarType,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// `initial` attribute.
    pub initial: Initial,
    /// Start value (`Start::None` exactly when `initial` is calculated).
    pub start: Start,
    /// Unit name (a [`UNITS`] entry), Real only.
    pub unit: Option<&'static str>,
    /// Lower bound (Real/Integer), inclusive.
    pub min: Option<f64>,
    /// Upper bound (Real/Integer), inclusive.
    pub max: Option<f64>,
    /// One-line description.
    pub description: &'static str,
}

/// A unit with its SI base-unit exponents (kg, m, s) and factor: value in base units =
/// factor × value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// Unit name as used in [`Variable::unit`].
    pub name: &'static str,
    /// Exponent of kg.
    pub kg: i32,
    /// Exponent of m.
    pub m: i32,
    /// Exponent of s.
    pub s: i32,
    /// Factor to the base unit (1 except for `%`, 0.01).
    pub factor: f64,
}

/// Unit definitions used by the table.
pub const UNITS: &[Unit] = &[
    Unit {
        name: "m",
        kg: 0,
        m: 1,
        s: 0,
        factor: 1.0,
    },
    Unit {
        name: "s",
        kg: 0,
        m: 0,
        s: 1,
        factor: 1.0,
    },
    Unit {
        name: "m/s",
        kg: 0,
        m: 1,
        s: -1,
        factor: 1.0,
    },
    Unit {
        name: "m/s2",
        kg: 0,
        m: 1,
        s: -2,
        factor: 1.0,
    },
    Unit {
        name: "N",
        kg: 1,
        m: 1,
        s: -2,
        factor: 1.0,
    },
    Unit {
        name: "Pa",
        kg: 1,
        m: -1,
        s: -2,
        factor: 1.0,
    },
    Unit {
        name: "1",
        kg: 0,
        m: 0,
        s: 0,
        factor: 1.0,
    },
    Unit {
        name: "%",
        kg: 0,
        m: 0,
        s: 0,
        factor: 0.01,
    },
];

/// A log category the FMU can log under (fmi2SetDebugLogging names them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogCategory {
    /// Category name.
    pub name: &'static str,
    /// Description.
    pub description: &'static str,
}

/// Log categories, in modelDescription.xml order.
pub const LOG_CATEGORIES: &[LogCategory] = &[
    LogCategory {
        name: "logEvents",
        description: "Lifecycle: meshing, model set-up, resets, state restores",
    },
    LogCategory {
        name: "logStatusWarning",
        description: "Messages with status fmi2Warning",
    },
    LogCategory {
        name: "logStatusDiscard",
        description: "Messages with status fmi2Discard (solver failures)",
    },
    LogCategory {
        name: "logStatusError",
        description: "Messages with status fmi2Error",
    },
    LogCategory {
        name: "logStatusFatal",
        description: "Messages with status fmi2Fatal",
    },
    LogCategory {
        name: "logCalls",
        description: "Every fmi2 function call with its arguments",
    },
];

/// Model name and the modelIdentifier (the shared library is `HeadModel.so`).
pub const MODEL_IDENTIFIER: &str = "HeadModel";

/// Default experiment: start 0 s, stop 10 ms, communication step 0.1 ms.
pub const DEFAULT_EXPERIMENT: (f64, f64, f64) = (0.0, 0.01, 1e-4);

macro_rules! param_real {
    ($name:expr, $vr:expr, $start:expr, $unit:expr, $min:expr, $max:expr, $desc:expr) => {
        Variable {
            name: $name,
            vr: $vr,
            ty: VarType::Real,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: Initial::Exact,
            start: Start::Real($start),
            unit: Some($unit),
            min: $min,
            max: $max,
            description: $desc,
        }
    };
}

macro_rules! param_int {
    ($name:expr, $vr:expr, $start:expr, $min:expr, $max:expr, $desc:expr) => {
        Variable {
            name: $name,
            vr: $vr,
            ty: VarType::Integer,
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            initial: Initial::Exact,
            start: Start::Integer($start),
            unit: None,
            min: Some($min),
            max: Some($max),
            description: $desc,
        }
    };
}

macro_rules! input_real {
    ($name:expr, $vr:expr, $unit:expr, $desc:expr) => {
        Variable {
            name: $name,
            vr: $vr,
            ty: VarType::Real,
            causality: Causality::Input,
            variability: Variability::Continuous,
            initial: Initial::Exact,
            start: Start::Real(0.0),
            unit: Some($unit),
            min: None,
            max: None,
            description: $desc,
        }
    };
}

macro_rules! output_real {
    ($name:expr, $vr:expr, $unit:expr, $desc:expr) => {
        Variable {
            name: $name,
            vr: $vr,
            ty: VarType::Real,
            causality: Causality::Output,
            variability: Variability::Continuous,
            initial: Initial::Calculated,
            start: Start::None,
            unit: Some($unit),
            min: None,
            max: None,
            description: $desc,
        }
    };
}

/// Value references, by meaning (the table [`VARIABLES`] binds them to names).
pub mod vr {
    /// Element size h (m).
    pub const ELEMENT_SIZE: u32 = 1;
    /// Mesh method (1 = voxel hexahedra, 2 = conforming tetrahedra).
    pub const MESH_METHOD: u32 = 2;
    /// Merge grey into white matter.
    pub const MERGE_BRAIN: u32 = 3;
    /// Element order (1 = linear, 2 = the paper's hybrid with quadratic tetrahedra).
    pub const MESH_ORDER: u32 = 24;
    /// Impact site x, y, z (m).
    pub const IMPACT_SITE: [u32; 3] = [4, 5, 6];
    /// Force-patch radius (m).
    pub const PATCH_RADIUS: u32 = 7;
    /// Blast propagation direction x, y, z.
    pub const BLAST_DIRECTION: [u32; 3] = [8, 9, 10];
    /// Blast front speed (m/s).
    pub const BLAST_SPEED: u32 = 11;
    /// Blast reflection factor.
    pub const BLAST_REFLECTION: u32 = 12;
    /// Mass-scaling target time step (s), 0 = none.
    pub const MASS_SCALING_TARGET: u32 = 13;
    /// Threads of the instance's pool (0 = available parallelism).
    pub const THREADS: u32 = 14;
    /// Path of the user's label volume ("" = default head).
    pub const LABEL_VOLUME: u32 = 15;
    /// Pressure injury threshold (Pa).
    pub const PRESSURE_THRESHOLD: u32 = 16;
    /// Maximum principal strain injury threshold.
    pub const STRAIN_THRESHOLD: u32 = 17;
    /// Von Mises injury threshold (Pa).
    pub const VON_MISES_THRESHOLD: u32 = 18;
    /// Solver steps between injury samples.
    pub const INJURY_SAMPLE_INTERVAL: u32 = 19;
    /// Impact force x, y, z (N).
    pub const FORCE: [u32; 3] = [20, 21, 22];
    /// Blast overpressure at the reference plane (Pa).
    pub const BLAST_PRESSURE: u32 = 23;
    /// Head CG acceleration x, y, z (m/s²).
    pub const HEAD_ACCELERATION: [u32; 3] = [30, 31, 32];
    /// Head CG velocity x, y, z (m/s).
    pub const HEAD_VELOCITY: [u32; 3] = [33, 34, 35];
    /// Head CG position x, y, z (m).
    pub const HEAD_POSITION: [u32; 3] = [36, 37, 38];
    /// Impact-site position x, y, z (m).
    pub const IMPACT_POSITION: [u32; 3] = [39, 40, 41];
    /// Impact-site velocity x, y, z (m/s).
    pub const IMPACT_VELOCITY: [u32; 3] = [42, 43, 44];
    /// Maximum brain pressure (Pa).
    pub const MAX_BRAIN_PRESSURE: u32 = 45;
    /// Minimum brain pressure (Pa).
    pub const MIN_BRAIN_PRESSURE: u32 = 46;
    /// Solver time step (s).
    pub const TIME_STEP: u32 = 47;
    /// Added mass (%).
    pub const ADDED_MASS: u32 = 48;
    /// Energy balance error (%).
    pub const ENERGY_ERROR: u32 = 49;
    /// Solver steps taken.
    pub const STEPS: u32 = 50;
    /// Solver time (s).
    pub const SOLVER_TIME: u32 = 51;
    /// Cumulative brain volume injured by pressure (%).
    pub const INJURED_PRESSURE: u32 = 52;
    /// Cumulative brain volume injured by maximum principal strain (%).
    pub const INJURED_STRAIN: u32 = 53;
    /// Cumulative brain volume injured by von Mises stress (%).
    pub const INJURED_VON_MISES: u32 = 54;
    /// Peak maximum principal strain over the brain.
    pub const PEAK_MPS: u32 = 55;
    /// CSDM15 (fraction of the brain volume).
    pub const CSDM15: u32 = 56;
    /// Sensor positions x, y, z (m): frontal, parietal, occipital, posterior fossa.
    pub const SENSOR_POSITION: [[u32; 3]; 4] =
        [[60, 61, 62], [63, 64, 65], [66, 67, 68], [69, 70, 71]];
    /// Sensor pressures (Pa), same order.
    pub const SENSOR_PRESSURE: [u32; 4] = [72, 73, 74, 75];
}

/// The pressure sensors, in [`vr::SENSOR_POSITION`] order (names as in the variable names).
pub const SENSOR_NAMES: [&str; 4] = ["frontal", "parietal", "occipital", "posteriorFossa"];

use crate::injury::sensors::{FRONTAL_MM, OCCIPITAL_MM, PARIETAL_MM, POSTERIOR_FOSSA_MM};

macro_rules! sensor_vars {
    ($k:expr, $name:literal, $mm:expr) => {
        [
            param_real!(concat!("sensor.", $name, ".x"), vr::SENSOR_POSITION[$k][0], $mm[0] * 1e-3, "m", None, None,
                "Sensor x (RAS, reference configuration; Nahum et al. 1977 site of the default head)"),
            param_real!(concat!("sensor.", $name, ".y"), vr::SENSOR_POSITION[$k][1], $mm[1] * 1e-3, "m", None, None,
                "Sensor y"),
            param_real!(concat!("sensor.", $name, ".z"), vr::SENSOR_POSITION[$k][2], $mm[2] * 1e-3, "m", None, None,
                "Sensor z"),
            output_real!(concat!("sensor.", $name, ".pressure"), vr::SENSOR_PRESSURE[$k], "Pa",
                "Pressure at the sensor: volume-weighted nodal average of the brain element pressures, interpolated at the point (last injury sample)"),
        ]
    };
}

const SENSOR_VARIABLES: [[Variable; 4]; 4] = [
    sensor_vars!(0, "frontal", FRONTAL_MM),
    sensor_vars!(1, "parietal", PARIETAL_MM),
    sensor_vars!(2, "occipital", OCCIPITAL_MM),
    sensor_vars!(3, "posteriorFossa", POSTERIOR_FOSSA_MM),
];

/// Every variable of the FMU, in modelDescription.xml order (index = position + 1).
pub const VARIABLES: &[Variable] = &[
    param_real!("mesh.elementSize", vr::ELEMENT_SIZE, 0.006, "m", Some(5e-4), Some(0.05),
        "Element size h: the hexahedron edge (method 1) or the BCC lattice spacing (method 2) the label volume is meshed at"),
    param_int!("mesh.method", vr::MESH_METHOD, 1, 1.0, 2.0,
        "Meshing route: 1 = voxel hexahedra (hex8, one element per resampled voxel); 2 = conforming multi-material tetrahedra on a body-centred-cubic lattice of spacing h (tet4, average nodal pressure)"),
    param_int!("mesh.order", vr::MESH_ORDER, 1, 1.0, 2.0,
        "Element order: 1 = linear (hex8 or tet4); 2 = the paper's hybrid (section 2.2): quadratic tetrahedra (tet10) in the brain, spinal cord, CSF, ventricles, venous sinuses and eyes, linear tetrahedra elsewhere (the air sinuses too: a gas has no shear stiffness), joined by mid-side ties; needs mesh.method = 2"),
    Variable {
        name: "mesh.mergeBrain",
        vr: vr::MERGE_BRAIN,
        ty: VarType::Boolean,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Initial::Exact,
        start: Start::Boolean(false),
        unit: None,
        min: None,
        max: None,
        description: "Merge grey into white matter (cerebrum and cerebellum) before meshing",
    },
    param_real!("impact.site.x", vr::IMPACT_SITE[0], 0.0, "m", None, None,
        "Impact site x (RAS); the patch is centred on the exterior node nearest the site"),
    param_real!("impact.site.y", vr::IMPACT_SITE[1], 0.066, "m", None, None,
        "Impact site y (RAS, anterior)"),
    param_real!("impact.site.z", vr::IMPACT_SITE[2], 0.049, "m", None, None,
        "Impact site z (RAS, superior)"),
    param_real!("impact.patchRadius", vr::PATCH_RADIUS, 0.015, "m", Some(1e-4), Some(0.2),
        "Radius of the force patch: exterior nodes within it share the force, area-weighted"),
    param_real!("blast.direction.x", vr::BLAST_DIRECTION[0], 0.0, "1", None, None,
        "Blast propagation direction x (normalised inside)"),
    param_real!("blast.direction.y", vr::BLAST_DIRECTION[1], -1.0, "1", None, None,
        "Blast propagation direction y (default: front to back)"),
    param_real!("blast.direction.z", vr::BLAST_DIRECTION[2], 0.0, "1", None, None,
        "Blast propagation direction z"),
    param_real!("blast.waveSpeed", vr::BLAST_SPEED, 727.0, "m/s", Some(1.0), Some(1e5),
        "Front speed c of the planar incident wave"),
    param_real!("blast.reflection", vr::BLAST_REFLECTION, 1.0, "1", Some(0.0), Some(10.0),
        "Reflection factor R on the facing exterior facets"),
    param_real!("solver.massScalingTarget", vr::MASS_SCALING_TARGET, 1e-6, "s", Some(0.0), Some(1e-3),
        "Target time step of selective mass scaling, variable: elements whose step falls below it as the mesh deforms get mass after each DoStep; 0 = no mass scaling (0.9 x stable step)"),
    param_int!("solver.threads", vr::THREADS, 0, 0.0, 1024.0,
        "Threads of this instance's own pool; 0 = available parallelism (results identical for any count)"),
    Variable {
        name: "mesh.labelVolume",
        vr: vr::LABEL_VOLUME,
        ty: VarType::String,
        causality: Causality::Parameter,
        variability: Variability::Fixed,
        initial: Initial::Exact,
        start: Start::String(""),
        unit: None,
        min: None,
        max: None,
        description: "Path of the user's NIfTI label volume (ids of the structure table); empty = the default head in resources/",
    },
    param_real!("injury.pressureThreshold", vr::PRESSURE_THRESHOLD, 173e3, "Pa", Some(1.0), Some(1e9),
        "Pressure above which a brain element counts as injured (compression; Zhang et al. 2004)"),
    param_real!("injury.strainThreshold", vr::STRAIN_THRESHOLD, 0.05, "1", Some(1e-6), Some(10.0),
        "Maximum principal (Green-Lagrange) strain above which a brain element counts as injured (Margulies et al. 1992)"),
    param_real!("injury.vonMisesThreshold", vr::VON_MISES_THRESHOLD, 11e3, "Pa", Some(1.0), Some(1e9),
        "Von Mises stress above which a brain element counts as injured (Kang et al. 1997)"),
    param_int!("injury.sampleInterval", vr::INJURY_SAMPLE_INTERVAL, 10, 1.0, 1_000_000.0,
        "Solver steps between samples of the injury metrics (at step counts divisible by it)"),
    input_real!("impact.force.x", vr::FORCE[0], "N", "Impact force x on the patch, held over the communication step"),
    input_real!("impact.force.y", vr::FORCE[1], "N", "Impact force y on the patch"),
    input_real!("impact.force.z", vr::FORCE[2], "N", "Impact force z on the patch"),
    input_real!("blast.overpressure", vr::BLAST_PRESSURE, "Pa",
        "Incident overpressure at the wave's reference plane (through the most upstream node); a facet at distance d sees p(t - d/c)"),
    output_real!("head.acceleration.x", vr::HEAD_ACCELERATION[0], "m/s2", "Skull CG acceleration x (mass-weighted, last solver step)"),
    output_real!("head.acceleration.y", vr::HEAD_ACCELERATION[1], "m/s2", "Skull CG acceleration y"),
    output_real!("head.acceleration.z", vr::HEAD_ACCELERATION[2], "m/s2", "Skull CG acceleration z"),
    output_real!("head.velocity.x", vr::HEAD_VELOCITY[0], "m/s", "Skull CG velocity x (leapfrog half step before the solver time)"),
    output_real!("head.velocity.y", vr::HEAD_VELOCITY[1], "m/s", "Skull CG velocity y"),
    output_real!("head.velocity.z", vr::HEAD_VELOCITY[2], "m/s", "Skull CG velocity z"),
    output_real!("head.position.x", vr::HEAD_POSITION[0], "m", "Skull CG position x (RAS)"),
    output_real!("head.position.y", vr::HEAD_POSITION[1], "m", "Skull CG position y"),
    output_real!("head.position.z", vr::HEAD_POSITION[2], "m", "Skull CG position z"),
    output_real!("impact.position.x", vr::IMPACT_POSITION[0], "m", "Force-patch position x (weighted average of its nodes)"),
    output_real!("impact.position.y", vr::IMPACT_POSITION[1], "m", "Force-patch position y"),
    output_real!("impact.position.z", vr::IMPACT_POSITION[2], "m", "Force-patch position z"),
    output_real!("impact.velocity.x", vr::IMPACT_VELOCITY[0], "m/s", "Force-patch velocity x (weighted average)"),
    output_real!("impact.velocity.y", vr::IMPACT_VELOCITY[1], "m/s", "Force-patch velocity y"),
    output_real!("impact.velocity.z", vr::IMPACT_VELOCITY[2], "m/s", "Force-patch velocity z"),
    output_real!("brain.maxPressure", vr::MAX_BRAIN_PRESSURE, "Pa", "Maximum pressure -tr(sigma)/3 over the brain elements (last force evaluation)"),
    output_real!("brain.minPressure", vr::MIN_BRAIN_PRESSURE, "Pa", "Minimum pressure over the brain elements (negative: tension)"),
    output_real!("solver.timeStep", vr::TIME_STEP, "s", "Solver time step dt"),
    output_real!("solver.addedMass", vr::ADDED_MASS, "%", "Mass added by mass scaling, percent of the unscaled mass"),
    output_real!("solver.energyError", vr::ENERGY_ERROR, "%", "Energy balance error |K + W_int - W_ext - K0| / max term"),
    Variable {
        name: "solver.steps",
        vr: vr::STEPS,
        ty: VarType::Integer,
        causality: Causality::Output,
        variability: Variability::Discrete,
        initial: Initial::Calculated,
        start: Start::None,
        unit: None,
        min: None,
        max: None,
        description: "Solver steps taken since the start (saturates at 2^31 - 1)",
    },
    output_real!("solver.time", vr::SOLVER_TIME, "s",
        "Solver time t0 + n dt: the communication time rounded down to whole solver steps (lags by less than dt)"),
    output_real!("injury.pressureInjuredVolume", vr::INJURED_PRESSURE, "%",
        "Cumulative brain volume whose pressure exceeded injury.pressureThreshold"),
    output_real!("injury.strainInjuredVolume", vr::INJURED_STRAIN, "%",
        "Cumulative brain volume whose maximum principal strain exceeded injury.strainThreshold"),
    output_real!("injury.vonMisesInjuredVolume", vr::INJURED_VON_MISES, "%",
        "Cumulative brain volume whose von Mises stress exceeded injury.vonMisesThreshold"),
    output_real!("injury.peakMPS", vr::PEAK_MPS, "1",
        "Largest running peak maximum principal strain over the brain elements"),
    output_real!("injury.csdm15", vr::CSDM15, "1",
        "CSDM15: fraction of the brain volume whose running peak MPS is above 0.15"),
    SENSOR_VARIABLES[0][0],
    SENSOR_VARIABLES[0][1],
    SENSOR_VARIABLES[0][2],
    SENSOR_VARIABLES[0][3],
    SENSOR_VARIABLES[1][0],
    SENSOR_VARIABLES[1][1],
    SENSOR_VARIABLES[1][2],
    SENSOR_VARIABLES[1][3],
    SENSOR_VARIABLES[2][0],
    SENSOR_VARIABLES[2][1],
    SENSOR_VARIABLES[2][2],
    SENSOR_VARIABLES[2][3],
    SENSOR_VARIABLES[3][0],
    SENSOR_VARIABLES[3][1],
    SENSOR_VARIABLES[3][2],
    SENSOR_VARIABLES[3][3],
];

/// The variable with value reference `vr` and type `ty`, if any.
pub fn lookup(vr: u32, ty: VarType) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.vr == vr && v.ty == ty)
}

/// The variable named `name`, if any.
pub fn by_name(name: &str) -> Option<&'static Variable> {
    VARIABLES.iter().find(|v| v.name == name)
}

/// 1-based index of the variable in [`VARIABLES`] (the ScalarVariable index of the XML).
pub fn index_of(vr: u32, ty: VarType) -> Option<usize> {
    VARIABLES
        .iter()
        .position(|v| v.vr == vr && v.ty == ty)
        .map(|i| i + 1)
}

/// FNV-1a, 64-bit, over `bytes` starting from `seed`.
fn fnv1a64(seed: u64, bytes: &[u8]) -> u64 {
    let mut h = seed;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The canonical text of the table that the instantiation token hashes: one line per
/// variable with every field, the units, log categories and the default experiment.
pub fn canonical_text() -> String {
    let mut s = format!("{MODEL_IDENTIFIER} {}\n", env!("CARGO_PKG_VERSION"));
    for v in VARIABLES {
        s.push_str(&format!(
            "{}|{}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{:?}|{}\n",
            v.name,
            v.vr,
            v.ty,
            v.causality,
            v.variability,
            v.initial,
            v.start,
            v.unit,
            v.min,
            v.max,
            v.description
        ));
    }
    for u in UNITS {
        s.push_str(&format!("unit {u:?}\n"));
    }
    for c in LOG_CATEGORIES {
        s.push_str(&format!("log {}\n", c.name));
    }
    s.push_str(&format!("experiment {:?}\n", DEFAULT_EXPERIMENT));
    s
}

/// The instantiation token (GUID) derived from the table: two FNV-1a 64-bit hashes (two
/// offset bases) of [`canonical_text`], formatted `{8-4-4-4-12}` hex digits. Any change of
/// the table changes the token, so a host with a stale modelDescription.xml is refused.
pub fn instantiation_token() -> String {
    let text = canonical_text();
    let a = fnv1a64(0xcbf2_9ce4_8422_2325, text.as_bytes());
    let b = fnv1a64(0x84222325_cbf29ce4, text.as_bytes());
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xffff,
        a & 0xffff,
        b >> 48,
        b & 0xffff_ffff_ffff
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_references_and_names_are_unique_and_starts_consistent() {
        for (i, a) in VARIABLES.iter().enumerate() {
            for b in &VARIABLES[i + 1..] {
                assert_ne!(a.vr, b.vr, "{} and {}", a.name, b.name);
                assert_ne!(a.name, b.name);
            }
            assert_eq!(
                a.initial == Initial::Calculated,
                a.start == Start::None,
                "{}",
                a.name
            );
            if let Some(u) = a.unit {
                assert!(UNITS.iter().any(|d| d.name == u), "{}: unit {u}", a.name);
                assert_eq!(a.ty, VarType::Real);
            }
            let start = match a.start {
                Start::Real(x) => Some(x),
                Start::Integer(k) => Some(k as f64),
                _ => None,
            };
            if let Some(x) = start {
                assert!(
                    a.min.is_none_or(|m| x >= m) && a.max.is_none_or(|m| x <= m),
                    "{}",
                    a.name
                );
            }
            // Continuous only for Real; parameters fixed.
            if a.variability == Variability::Continuous {
                assert_eq!(a.ty, VarType::Real, "{}", a.name);
            }
            if a.causality == Causality::Parameter {
                assert_eq!(a.variability, Variability::Fixed);
            }
        }
        assert_eq!(
            lookup(vr::FORCE[1], VarType::Real).unwrap().name,
            "impact.force.y"
        );
        assert!(lookup(vr::FORCE[1], VarType::Integer).is_none());
        assert_eq!(index_of(vr::ELEMENT_SIZE, VarType::Real), Some(1));
        assert_eq!(by_name("solver.steps").unwrap().vr, vr::STEPS);
    }

    #[test]
    fn fnv1a_matches_the_published_test_vectors() {
        // FNV-1a 64 of "" is the offset basis; of "a" is 0xaf63dc4c8601ec8c.
        assert_eq!(fnv1a64(0xcbf2_9ce4_8422_2325, b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a64(0xcbf2_9ce4_8422_2325, b"a"), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(
            fnv1a64(0xcbf2_9ce4_8422_2325, b"foobar"),
            0x8594_4171_f739_67e8
        );
    }

    #[test]
    fn token_is_a_guid_and_depends_on_the_text() {
        let t = instantiation_token();
        assert_eq!(t.len(), 38);
        let parts: Vec<usize> = t[1..37].split('-').map(|p| p.len()).collect();
        assert_eq!(parts, [8, 4, 4, 4, 12]);
        assert_eq!(t, instantiation_token());
        let a = fnv1a64(0xcbf2_9ce4_8422_2325, canonical_text().as_bytes());
        let mut other = canonical_text();
        other.push('x');
        assert_ne!(a, fnv1a64(0xcbf2_9ce4_8422_2325, other.as_bytes()));
    }
}
