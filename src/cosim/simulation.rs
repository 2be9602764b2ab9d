//! [`HeadSimulation`]: one co-simulation instance of the head model.
//!
//! **Life cycle** (FMI 2.0 CS, checked against [`super::fsm`] on every call): parameters
//! and inputs are set in `Instantiated`/`InitializationMode`; at
//! [`HeadSimulation::exit_initialization_mode`] the label volume (the default head from the
//! resources folder, or the embedded one, or the user's file) is meshed at the element size
//! by the route of `mesh.method` ([`mesh_method`]: 1 voxel hex8, 2 conforming BCC tet4,
//! whose pressure is the solver's average nodal pressure) and the element order of
//! `mesh.order` ([`mesh_order`]: 1 linear, 2 the paper's hybrid with quadratic tetrahedra
//! in the brain, CSF, ventricles, veins and eyes, tied to the linear rest; the air sinuses
//! stay linear, [`crate::solver::gas_free_quadratic`]), converted with the material
//! library, and the solver model is built with selective mass
//! scaling to the target step (unless 0), in the instance's own rayon pool. Meshing at exit
//! (not at enter) lets every parameter be set in initialisation mode too.
//!
//! **Loads.** The force input F (N) is shared by the force patch: the exterior nodes within
//! the patch radius of the *exterior node nearest the impact-site parameter* (so a site a
//! few millimetres off the coarse surface still finds it), area-weighted, f_I = w_I F. The
//! overpressure input p (Pa) is the pressure at the wave's reference plane, the plane normal
//! to the blast direction n through the most upstream node (min X·n); a facing exterior
//! facet at distance d from the plane gets R p_in(t − d/c) (see
//! [`crate::solver::IncidentWave`]). The input is recorded as a piecewise-constant history
//! (value, from the solver time at which it was first used) in the state, so p_in(t − d/c)
//! is exact after any number of steps, restores and deserialisations.
//!
//! **Stepping.** The solver has a step Δt (explicit central difference), constant within a
//! DoStep; after each DoStep the deformed mesh is checked
//! ([`crate::solver::Model::update_time_step`]): with mass scaling (a positive
//! `solver.massScalingTarget`) the elements whose step fell below the target are re-scaled (variable mass scaling,
//! momentum kept; output `solver.addedMass` rises) and Δt stays; without it Δt is lowered
//! when the stable step fell below it (a new constant-Δt segment from t0 = the time
//! reached). Restored FMU states bring their own Δt and masses
//! ([`crate::solver::Model::adopt_state`]). A DoStep
//! from t_c to t_c + h performs the solver steps n with t0 + n Δt < t0 + N Δt, where
//! N = ⌊(t_c + h − t0)/Δt + ε⌋ and ε = [`COMM_TOLERANCE_STEPS`] = 10⁻³: the communication
//! time is rounded *down* to whole solver steps, within ε Δt. No shorter last step is taken
//! (the step is the stable one and the model is set up for it), so the solver time lags the
//! communication time by less than Δt (output `solver.time`); with h a multiple of Δt (the
//! mass-scaling target makes Δt exactly that target, e.g. 1 µs against h = 0.1 ms) there is
//! no lag at all. Inputs are held over the step. The communication point must equal the
//! instance's time within ε Δt + 10⁻¹² |t|; h must be > 0 and not pass the stop time by more
//! than that tolerance. Any h (variable step sizes) is accepted.
//!
//! **Outputs** (at the solver time t_n): skull (tables and diploë) mass-weighted CG position
//! Σ m (X + u) / Σ m and velocity Σ m v / Σ m (leapfrog v^{n−1/2}); acceleration
//! Σ (f^ext − f^int) / Σ m at the last step's force evaluation; the patch's weighted
//! position and velocity Σ w (X + u), Σ w v; max/min over the brain elements of
//! p = −tr σ / 3 from the last force evaluation; Δt, added mass (%), energy balance error
//! (%), step count; from [`crate::injury::InjuryTracker`] over the brain (sampled after every
//! solver step whose count is divisible by `injury.sampleInterval`, with the thresholds of
//! the parameters): cumulative injured volume (%) by pressure, maximum principal strain and
//! von Mises stress, the peak MPS and CSDM15; the pressure at the four sensors
//! ([`crate::injury::sensors::SensorSet`], the Nahum sites by default; a sensor outside every
//! brain element of a coarse mesh moves to the nearest brain element's centre, with a
//! warning), from the same samples.
//!
//! **Snapshots** ([`Snapshot`]): everything that evolves (state-machine state, parameters,
//! inputs, times, the solver state, the input history, the injury tracker's state, the
//! outputs), serde; as bytes with a
//! header: magic `HMFMUST\0`, format version (u32 LE), the instantiation token, the payload
//! length (u64 LE), JSON payload (exact float round trip), FNV-1a checksum (u64 LE). A
//! truncated or altered blob is refused. Restoring a snapshot whose parameters differ from
//! the built model's (or into a fresh instance) rebuilds the model from them first.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::fsm::{allowed, FmiFunction, FmiState, Status};
use super::variables::{self, vr, Causality, Start, VarType, Variable};
use super::CosimError;
use crate::anatomy::{self, StructureTable};
use crate::image::{read_labels, LabelVolume};
use crate::injury::sensors::{Sensor, SensorSet};
use crate::injury::{self, InjuryState, InjuryTracker, Selection, Thresholds, TrackerOptions};
use crate::material::MaterialLibrary;
use crate::mesh::{build_mesh, Merge, MeshMethod, MeshOptions, Solids};
use crate::solver::{
    facet_midsides, from_mesh, solver_structure, IncidentWave, MassScaling, Model, PressureHistory,
    Scratch, SolverConfig, SolverState,
};

/// Tolerance, in solver steps, of communication points and of rounding a communication
/// time to whole solver steps.
pub const COMM_TOLERANCE_STEPS: f64 = 1e-3;

/// Snapshot format version (bump when [`Snapshot`] changes).
pub const SNAPSHOT_VERSION: u32 = 4;

const SNAPSHOT_MAGIC: &[u8; 8] = b"HMFMUST\0";

/// Skull structures for the head kinematics outputs.
pub const SKULL_KEYS: [&str; 2] = ["skull_table", "skull_diploe"];

/// The fixed parameters (SI units), defaults from the table's start values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Parameters {
    /// Element size h (m).
    pub element_size: f64,
    /// Mesh method: 1 = voxel hexahedra (hex8), 2 = conforming BCC tetrahedra (tet4 with
    /// average nodal pressure), as [`MeshMethod::Hex`] and [`MeshMethod::Tet`].
    pub mesh_method: i32,
    /// Element order: 1 = linear (hex8 or tet4); 2 = the paper's hybrid, quadratic
    /// tetrahedra (tet10) in [`crate::solver::gas_free_quadratic`] and linear ones elsewhere, joined by
    /// mid-side ties (needs `mesh_method` 2), as [`mesh_order`].
    pub mesh_order: i32,
    /// Merge grey into white matter.
    pub merge_brain: bool,
    /// Impact site (m, RAS).
    pub impact_site: [f64; 3],
    /// Patch radius (m).
    pub patch_radius: f64,
    /// Blast propagation direction (normalised at set-up).
    pub blast_direction: [f64; 3],
    /// Blast front speed c (m/s).
    pub blast_speed: f64,
    /// Reflection factor R.
    pub blast_reflection: f64,
    /// Mass-scaling target step (s); 0 = none.
    pub mass_scaling_target: f64,
    /// Threads (0 = available parallelism).
    pub threads: i32,
    /// User label volume path ("" = default head).
    pub label_volume: String,
    /// Injury thresholds: pressure (Pa), strain, von Mises (Pa).
    pub thresholds: [f64; 3],
    /// Solver steps between injury samples.
    pub injury_sample_interval: i32,
    /// Sensor positions (m), [`variables::SENSOR_NAMES`] order.
    pub sensors: [[f64; 3]; 4],
}

fn start_real(vr: u32) -> f64 {
    match variables::lookup(vr, VarType::Real).map(|v| v.start) {
        Some(Start::Real(x)) => x,
        _ => f64::NAN,
    }
}

fn start_int(vr: u32) -> i32 {
    match variables::lookup(vr, VarType::Integer).map(|v| v.start) {
        Some(Start::Integer(k)) => k,
        _ => 0,
    }
}

impl Default for Parameters {
    /// The start values of [`variables::VARIABLES`].
    fn default() -> Self {
        Self {
            element_size: start_real(vr::ELEMENT_SIZE),
            mesh_method: start_int(vr::MESH_METHOD),
            mesh_order: start_int(vr::MESH_ORDER),
            merge_brain: matches!(
                variables::lookup(vr::MERGE_BRAIN, VarType::Boolean).map(|v| v.start),
                Some(Start::Boolean(true))
            ),
            impact_site: vr::IMPACT_SITE.map(start_real),
            patch_radius: start_real(vr::PATCH_RADIUS),
            blast_direction: vr::BLAST_DIRECTION.map(start_real),
            blast_speed: start_real(vr::BLAST_SPEED),
            blast_reflection: start_real(vr::BLAST_REFLECTION),
            mass_scaling_target: start_real(vr::MASS_SCALING_TARGET),
            threads: start_int(vr::THREADS),
            label_volume: String::new(),
            thresholds: [
                start_real(vr::PRESSURE_THRESHOLD),
                start_real(vr::STRAIN_THRESHOLD),
                start_real(vr::VON_MISES_THRESHOLD),
            ],
            injury_sample_interval: start_int(vr::INJURY_SAMPLE_INTERVAL),
            sensors: vr::SENSOR_POSITION.map(|p| p.map(start_real)),
        }
    }
}

/// The inputs, held over a communication step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Inputs {
    /// Impact force (N).
    pub force: [f64; 3],
    /// Overpressure at the reference plane (Pa).
    pub blast_pressure: f64,
}

/// The outputs at the solver time (module doc).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Outputs {
    /// Skull CG acceleration (m/s²).
    pub head_acceleration: [f64; 3],
    /// Skull CG velocity (m/s).
    pub head_velocity: [f64; 3],
    /// Skull CG position (m).
    pub head_position: [f64; 3],
    /// Patch position (m).
    pub impact_position: [f64; 3],
    /// Patch velocity (m/s).
    pub impact_velocity: [f64; 3],
    /// Max brain pressure (Pa).
    pub max_brain_pressure: f64,
    /// Min brain pressure (Pa).
    pub min_brain_pressure: f64,
    /// Solver Δt (s).
    pub time_step: f64,
    /// Added mass (%).
    pub added_mass_percent: f64,
    /// Energy balance error (%).
    pub energy_error_percent: f64,
    /// Solver steps.
    pub steps: u64,
    /// Solver time (s).
    pub solver_time: f64,
    /// Cumulative injured brain volume (%) by pressure, strain, von Mises.
    pub injured_percent: [f64; 3],
    /// Peak MPS.
    pub peak_mps: f64,
    /// CSDM15 (fraction).
    pub csdm15: f64,
    /// Sensor pressures (Pa).
    pub sensor_pressure: [f64; 4],
}

/// Everything that evolves in an instance (module doc), restorable bit-identically.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    state: FmiState,
    params: Parameters,
    inputs: Inputs,
    start_time: f64,
    stop_time: Option<f64>,
    time: f64,
    solver: Option<SolverState>,
    /// (solver time from which the value holds, overpressure Pa), ascending times.
    pressure_history: Vec<(f64, f64)>,
    /// The injury tracker's running values.
    injury: Option<InjuryState>,
    outputs: Outputs,
    terminate_requested: bool,
    last_successful_time: f64,
}

fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

impl Snapshot {
    /// The snapshot as bytes (module doc). Errors if a value cannot be encoded (a
    /// non-finite number after a solver failure).
    pub fn to_bytes(&self) -> Result<Vec<u8>, CosimError> {
        let payload = serde_json::to_vec(self)
            .map_err(|e| CosimError::Snapshot(format!("cannot encode the state: {e}")))?;
        let token = variables::instantiation_token();
        let mut out = Vec::with_capacity(payload.len() + 64);
        out.extend_from_slice(SNAPSHOT_MAGIC);
        out.extend_from_slice(&SNAPSHOT_VERSION.to_le_bytes());
        out.extend_from_slice(token.as_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        out.extend_from_slice(&fnv1a64(&payload).to_le_bytes());
        Ok(out)
    }

    /// Decodes [`Self::to_bytes`]; errors name what is wrong (magic, version, token,
    /// length, checksum, payload).
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, CosimError> {
        let bad = |s: String| CosimError::Snapshot(s);
        let token = variables::instantiation_token();
        let head = SNAPSHOT_MAGIC.len() + 4 + token.len() + 8;
        if bytes.len() < head + 8 {
            return Err(bad(format!(
                "serialized state of {} bytes is truncated (header alone is {} bytes)",
                bytes.len(),
                head + 8
            )));
        }
        if &bytes[..8] != SNAPSHOT_MAGIC {
            return Err(bad("not a HeadModel FMU state (bad magic)".into()));
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if version != SNAPSHOT_VERSION {
            return Err(bad(format!(
                "state format version {version}, this FMU reads version {SNAPSHOT_VERSION}"
            )));
        }
        if &bytes[12..12 + token.len()] != token.as_bytes() {
            return Err(bad(
                "state was written by an FMU with another instantiation token".into(),
            ));
        }
        let at = 12 + token.len();
        let len = u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes")) as usize;
        let want = head.checked_add(len).and_then(|x| x.checked_add(8));
        if want != Some(bytes.len()) {
            return Err(bad(format!(
                "serialized state of {} bytes, its header says {} (truncated or padded)",
                bytes.len(),
                want.map_or("more than addressable".to_string(), |w| w.to_string())
            )));
        }
        let payload = &bytes[head..head + len];
        let sum = u64::from_le_bytes(bytes[head + len..].try_into().expect("8 bytes"));
        if sum != fnv1a64(payload) {
            return Err(bad(
                "checksum mismatch: the serialized state is corrupt".into()
            ));
        }
        serde_json::from_slice(payload).map_err(|e| bad(format!("cannot decode the state: {e}")))
    }

    /// The communication time of the snapshot (s).
    pub fn time(&self) -> f64 {
        self.time
    }
}

/// A log message produced by the facade (the C ABI passes it to the host logger).
#[derive(Debug, Clone, PartialEq)]
pub struct LogRecord {
    /// Status of the message (its category is [`Status::category`]).
    pub status: Status,
    /// The message.
    pub message: String,
}

/// The model built at exit of initialisation.
struct Built {
    params: Parameters,
    model: Model,
    scratch: Scratch,
    pool: rayon::ThreadPool,
    initial: SolverState,
    skull_nodes: Vec<u32>,
    skull_mass: f64,
    /// Brain solid elements, global solver indices (hexahedra, linear then quadratic
    /// tetrahedra: [`crate::solver::Mesh::solid_corners`]), ascending.
    brain_elements: Vec<u32>,
    patch_nodes: Vec<u32>,
    patch_weights: Vec<f64>,
    site: [f64; 3],
    wave: IncidentWave,
    added_mass_percent: f64,
    /// Injury metrics over the brain (None when the mesh has no brain elements).
    tracker: Option<InjuryTracker>,
    /// The pressure sensors located in the brain (with the tracker).
    sensors: Option<SensorSet>,
}

/// One co-simulation instance (module doc).
pub struct HeadSimulation {
    name: String,
    resources: Option<PathBuf>,
    snap: Snapshot,
    built: Option<Built>,
    log: Vec<LogRecord>,
}

impl std::fmt::Debug for HeadSimulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HeadSimulation")
            .field("name", &self.name)
            .field("resources", &self.resources)
            .field("state", &self.snap.state)
            .field("time", &self.snap.time)
            .finish_non_exhaustive()
    }
}

fn fresh_snapshot() -> Snapshot {
    Snapshot {
        state: FmiState::Instantiated,
        params: Parameters::default(),
        inputs: Inputs::default(),
        start_time: 0.0,
        stop_time: None,
        time: 0.0,
        solver: None,
        pressure_history: Vec::new(),
        injury: None,
        outputs: Outputs::default(),
        terminate_requested: false,
        last_successful_time: 0.0,
    }
}

/// The overpressure at the reference plane at time τ from the recorded history
/// (piecewise constant; 0 before the first entry).
fn history_value(h: &[(f64, f64)], tau: f64) -> f64 {
    let k = h.partition_point(|&(t, _)| t <= tau);
    if k == 0 {
        0.0
    } else {
        h[k - 1].1
    }
}

/// The mesher route of the `mesh.method` parameter: 1 → [`MeshMethod::Hex`] (voxel hex8),
/// 2 → [`MeshMethod::Tet`] (conforming BCC tet4, the solver's average nodal pressure
/// formulation); anything else is an error naming the parameter.
pub fn mesh_method(code: i32) -> Result<MeshMethod, CosimError> {
    match code {
        1 => Ok(MeshMethod::Hex),
        2 => Ok(MeshMethod::Tet),
        _ => Err(CosimError::InvalidValue {
            name: "mesh.method".into(),
            value: code.to_string(),
            reason: "must be 1 (voxel hexahedra) or 2 (conforming tetrahedra)".into(),
        }),
    }
}

/// Whether the `mesh.order` parameter asks for quadratic tetrahedra, with `mesh.method` =
/// `method`: 1 → linear elements (false); 2 → the paper's hybrid (true,
/// [`crate::solver::gas_free_quadratic`]), which needs `mesh.method` = 2 (the voxel hexahedra have no
/// quadratic form); anything else is an error naming the parameter.
pub fn mesh_order(order: i32, method: i32) -> Result<bool, CosimError> {
    match (order, method) {
        (1, _) => Ok(false),
        (2, 2) => Ok(true),
        (2, _) => Err(CosimError::InvalidValue {
            name: "mesh.order".into(),
            value: order.to_string(),
            reason: format!(
                "quadratic elements need mesh.method = 2 (conforming tetrahedra), not {method}"
            ),
        }),
        _ => Err(CosimError::InvalidValue {
            name: "mesh.order".into(),
            value: order.to_string(),
            reason: "must be 1 (linear elements) or 2 (the paper's hybrid: quadratic \
                     tetrahedra in the brain, CSF, ventricles, veins and eyes)"
                .into(),
        }),
    }
}

fn read_resource_labels(path: &Path) -> Result<LabelVolume, CosimError> {
    read_labels(path).map_err(|e| CosimError::Resource {
        path: path.display().to_string(),
        reason: e.to_string(),
    })
}

impl HeadSimulation {
    /// A new instance named `name` in state Instantiated; `resources` is the FMU's
    /// resources folder (default head, compartments, structures.json, materials.json),
    /// `None` for the data embedded in the library.
    pub fn new(name: &str, resources: Option<PathBuf>) -> Self {
        Self {
            name: name.to_string(),
            resources,
            snap: fresh_snapshot(),
            built: None,
            log: Vec::new(),
        }
    }

    /// The instance name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The current state of the state machine.
    pub fn state(&self) -> FmiState {
        self.snap.state
    }

    /// The current communication time (s).
    pub fn time(&self) -> f64 {
        self.snap.time
    }

    /// The parameters.
    pub fn parameters(&self) -> &Parameters {
        &self.snap.params
    }

    /// The solver model, once built.
    pub fn model(&self) -> Option<&Model> {
        self.built.as_ref().map(|b| &b.model)
    }

    /// The solver state, once initialised.
    pub fn solver_state(&self) -> Option<&SolverState> {
        self.snap.solver.as_ref()
    }

    /// The force patch: (nodes, weights, the exterior node position it is centred on).
    pub fn patch(&self) -> Option<(&[u32], &[f64], [f64; 3])> {
        self.built
            .as_ref()
            .map(|b| (&b.patch_nodes[..], &b.patch_weights[..], b.site))
    }

    /// The incident wave the overpressure input drives.
    pub fn wave(&self) -> Option<&IncidentWave> {
        self.built.as_ref().map(|b| &b.wave)
    }

    /// The outputs.
    pub fn outputs(&self) -> &Outputs {
        &self.snap.outputs
    }

    /// Messages produced since the last call (drained).
    pub fn take_log(&mut self) -> Vec<LogRecord> {
        std::mem::take(&mut self.log)
    }

    fn event(&mut self, message: String) {
        self.log.push(LogRecord {
            status: Status::Ok,
            message,
        });
    }

    /// Puts the instance into Fatal (the C ABI does so after a caught panic).
    pub fn set_fatal(&mut self) {
        self.snap.state = FmiState::Fatal;
    }

    /// Puts the instance into Error unless it is Fatal (the C ABI does so when it refuses
    /// an argument itself, e.g. a null array).
    pub fn set_error(&mut self) {
        if self.snap.state != FmiState::Fatal {
            self.snap.state = FmiState::Error;
        }
    }

    /// Checks that `f` is allowed now; otherwise the instance goes to Error (a Fatal one
    /// stays Fatal).
    pub fn guard(&mut self, f: FmiFunction) -> Result<(), CosimError> {
        if allowed(f, self.snap.state) {
            Ok(())
        } else {
            let e = CosimError::IllegalCall {
                function: f,
                state: self.snap.state,
            };
            // Fatal is final: only fmi2FreeInstance may follow, so a refused call must
            // not lower it to Error (where getters, Reset and SetFMUstate work again).
            if self.snap.state != FmiState::Fatal {
                self.snap.state = FmiState::Error;
            }
            Err(e)
        }
    }

    /// Records the outcome of a call: on error the state goes to Error (Discard of a
    /// DoStep: StepFailed).
    fn outcome<T>(&mut self, f: FmiFunction, r: Result<T, CosimError>) -> Result<T, CosimError> {
        if let Err(e) = &r {
            self.snap.state = e.status().next_state(f, self.snap.state, self.snap.state);
        }
        r
    }

    /// fmi2SetupExperiment: start time and optional stop time (s).
    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetupExperiment)?;
        let r = if !start.is_finite() {
            Err(CosimError::InvalidValue {
                name: "startTime".into(),
                value: start.to_string(),
                reason: "must be finite".into(),
            })
        } else if stop.is_some_and(|s| !(s.is_finite() && s >= start)) {
            Err(CosimError::InvalidValue {
                name: "stopTime".into(),
                value: format!("{stop:?}"),
                reason: format!("must be finite and ≥ the start time {start} s"),
            })
        } else {
            self.snap.start_time = start;
            self.snap.stop_time = stop;
            self.snap.time = start;
            self.snap.last_successful_time = start;
            Ok(())
        };
        self.outcome(FmiFunction::SetupExperiment, r)
    }

    /// fmi2EnterInitializationMode.
    pub fn enter_initialization_mode(&mut self) -> Result<(), CosimError> {
        self.guard(FmiFunction::EnterInitializationMode)?;
        self.snap.state = FmiState::InitializationMode;
        Ok(())
    }

    /// fmi2ExitInitializationMode: meshes and builds the model (module doc).
    pub fn exit_initialization_mode(&mut self) -> Result<(), CosimError> {
        self.guard(FmiFunction::ExitInitializationMode)?;
        let r = self.initialise();
        self.outcome(FmiFunction::ExitInitializationMode, r)
    }

    fn initialise(&mut self) -> Result<(), CosimError> {
        let params = self.snap.params.clone();
        self.ensure_built(&params)?;
        let b = self.built.as_mut().expect("built above");
        let mut state = b.initial.clone();
        // A model reused after a reset may have lowered its step or re-scaled masses: back
        // to the initial ones.
        b.model
            .adopt_state(&mut state)
            .map_err(|e| CosimError::Step(e.to_string()))?;
        state.t0 = self.snap.start_time;
        self.snap.injury = b.tracker.as_mut().map(|t| {
            t.reset();
            t.state().clone()
        });
        self.snap.solver = Some(state);
        self.snap.pressure_history.clear();
        self.snap.terminate_requested = false;
        self.snap.time = self.snap.start_time;
        self.snap.last_successful_time = self.snap.start_time;
        self.update_outputs();
        self.snap.state = FmiState::StepComplete;
        Ok(())
    }

    /// Builds the model for `params` unless the built one already has them.
    fn ensure_built(&mut self, params: &Parameters) -> Result<(), CosimError> {
        if self.built.as_ref().is_some_and(|b| &b.params == params) {
            return Ok(());
        }
        self.built = None;
        let built = self.build(params)?;
        self.built = Some(built);
        Ok(())
    }

    fn build(&mut self, p: &Parameters) -> Result<Built, CosimError> {
        let t_start = std::time::Instant::now();
        let (table, library, labels, compartments) = self.load_inputs(p)?;
        let threads = if p.threads > 0 {
            p.threads as usize
        } else {
            std::thread::available_parallelism().map_or(1, |n| n.get())
        };
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .map_err(|e| CosimError::Setup(format!("thread pool of {threads} threads: {e}")))?;
        let mut options = MeshOptions::with_element_size(p.element_size);
        options.method = mesh_method(p.mesh_method)?;
        if mesh_order(p.mesh_order, p.mesh_method)? {
            options.quadratic = crate::solver::gas_free_quadratic(
                &[crate::mesh::QUADRATIC_PAPER.into()],
                &table,
                &library,
            )
            .0;
        }
        if p.merge_brain {
            options.merges = vec![
                Merge {
                    from: vec!["cerebrum_grey_matter".into()],
                    to: "cerebrum_white_matter".into(),
                },
                Merge {
                    from: vec!["cerebellum_grey_matter".into()],
                    to: "cerebellum_white_matter".into(),
                },
            ];
        }
        let (mesh, report) = pool
            .install(|| build_mesh(&labels, compartments.as_ref(), &table, &options))
            .map_err(|e| CosimError::Setup(format!("meshing: {e}")))?;
        for w in &report.warnings {
            self.log.push(LogRecord {
                status: Status::Warning,
                message: format!("mesh: {w}"),
            });
        }
        let input = from_mesh(&mesh, &library, &table)
            .map_err(|e| CosimError::Setup(format!("mesh to solver: {e}")))?;
        let config = SolverConfig {
            t0: 0.0,
            mass_scaling: (p.mass_scaling_target > 0.0)
                .then(|| MassScaling::to_target(p.mass_scaling_target)),
            ..SolverConfig::default()
        };
        let (model, initial) = pool
            .install(|| input.into_model(config))
            .map_err(|e| CosimError::Setup(format!("solver model: {e}")))?;
        let mut added_mass_percent = 0.0;
        if let Some(r) = model.mass_scaling() {
            added_mass_percent = 100.0 * r.added_fraction;
            for w in &r.warnings {
                self.log.push(LogRecord {
                    status: Status::Warning,
                    message: format!("mass scaling: {w}"),
                });
            }
        }
        // Sets.
        let mut skull_nodes: Vec<u32> = mesh
            .node_sets
            .iter()
            .filter(|s| SKULL_KEYS.contains(&s.name.as_str()))
            .flat_map(|s| s.ids.iter().copied())
            .collect();
        skull_nodes.sort_unstable();
        skull_nodes.dedup();
        if skull_nodes.is_empty() {
            self.log.push(LogRecord {
                status: Status::Warning,
                message: "no skull nodes in the mesh: head kinematics are of all nodes".into(),
            });
            skull_nodes = (0..mesh.nodes.len() as u32).collect();
        }
        let skull_mass: f64 = skull_nodes.iter().map(|&n| model.mass()[n as usize]).sum();
        // The brain's solver elements (hexahedra, tet4, tet10 order): the injury selection.
        let selection = match Selection::brain(&solver_structure(&mesh), &table) {
            Ok(s) => Some(s),
            Err(e) => {
                self.log.push(LogRecord {
                    status: Status::Warning,
                    message: format!("no brain elements in the mesh ({e}): brain pressures stay 0"),
                });
                None
            }
        };
        let brain_elements: Vec<u32> = selection
            .as_ref()
            .map_or_else(Vec::new, |s| s.elements().to_vec());
        // Force patch around the exterior node nearest the site.
        let mut on_surface = vec![false; mesh.nodes.len()];
        for f in &mesh.exterior {
            for &n in &f.nodes {
                on_surface[n as usize] = true;
            }
        }
        let d2 = |x: [f64; 3], y: [f64; 3]| (0..3).map(|a| (x[a] - y[a]).powi(2)).sum::<f64>();
        let site = mesh
            .nodes
            .iter()
            .zip(&on_surface)
            .filter(|(_, &s)| s)
            .map(|(x, _)| *x)
            .min_by(|a, b| d2(*a, p.impact_site).total_cmp(&d2(*b, p.impact_site)))
            .ok_or_else(|| CosimError::Setup("the mesh has no exterior surface".into()))?;
        // Mid-edge nodes of the quadratic exterior facets (none on a linear mesh): such a
        // facet loads its mid-edge nodes (crate::solver::loads module doc).
        let midsides = match &mesh.solids {
            Solids::Tet10(mixed) => facet_midsides(&mesh.exterior, mixed)
                .map_err(|e| CosimError::Setup(format!("quadratic exterior facets: {e}")))?,
            _ => Vec::new(),
        };
        let patch = crate::solver::ForcePatch::new_quadratic(
            &mesh.nodes,
            &mesh.exterior,
            &midsides,
            site,
            p.patch_radius,
            crate::solver::ForceHistory::table(vec![(0.0, [0.0; 3])])
                .map_err(|e| CosimError::Setup(e.to_string()))?,
        )
        .map_err(|e| CosimError::Setup(format!("force patch: {e}")))?;
        // Wave plane through the most upstream node.
        let len = p.blast_direction.iter().map(|c| c * c).sum::<f64>().sqrt();
        if !(len > 0.0 && len.is_finite()) {
            return Err(CosimError::InvalidValue {
                name: "blast.direction".into(),
                value: format!("{:?}", p.blast_direction),
                reason: "must be a finite non-zero vector".into(),
            });
        }
        let n = p.blast_direction.map(|c| c / len);
        let point = mesh
            .nodes
            .iter()
            .copied()
            .min_by(|a, b| crate::geom::dot(*a, n).total_cmp(&crate::geom::dot(*b, n)))
            .ok_or_else(|| CosimError::Setup("the mesh has no nodes".into()))?;
        let wave = IncidentWave::new_quadratic(
            &mesh.exterior,
            &midsides,
            &mesh.nodes,
            PressureHistory::default(),
            point,
            n,
            p.blast_speed,
            p.blast_reflection,
        )
        .map_err(|e| CosimError::Setup(format!("incident wave: {e}")))?;
        self.event(format!(
            "model built in {:.2} s: h = {} m, {} {}, {} nodes, {} exterior facets, dt = {:e} s, added mass {:.3} %, {} patch nodes, {} facets facing the blast, {threads} threads",
            t_start.elapsed().as_secs_f64(),
            p.element_size,
            mesh.solids.len(),
            match &mesh.solids {
                Solids::Hex8(_) => "hexahedra".to_string(),
                Solids::Tet4(_) => "tetrahedra".to_string(),
                Solids::Tet10(_) => format!(
                    "tetrahedra ({} quadratic, {} tied mid-edge nodes)",
                    model.mesh().tet10.len(),
                    model.mesh().ties.len()
                ),
            },
            model.mesh().nodes.len(),
            mesh.exterior.len(),
            model.dt(),
            added_mass_percent,
            patch.nodes.len(),
            wave.loaded_facets()
        ));
        let tracker = if let Some(selection) = selection {
            let options = TrackerOptions {
                thresholds: Thresholds::new(p.thresholds[0], p.thresholds[1], p.thresholds[2])
                    .map_err(|e| CosimError::Setup(format!("injury: {e}")))?,
                ..TrackerOptions::default()
            };
            Some(
                InjuryTracker::new(&model, selection, options)
                    .map_err(|e| CosimError::Setup(format!("injury tracker: {e}")))?,
            )
        } else {
            None
        };
        // Sensors: located in the brain; a point outside every brain element (a coarse mesh
        // or a user head) moves to the centre of the nearest brain element, with a warning.
        let mut sensors = None;
        if let Some(t) = &tracker {
            let sel = t.selection().clone();
            let mut placed = Vec::with_capacity(4);
            for (k, name) in variables::SENSOR_NAMES.iter().enumerate() {
                let s = Sensor::new(*name, p.sensors[k]);
                if SensorSet::locate(vec![s.clone()], model.mesh(), &sel).is_ok() {
                    placed.push(s);
                    continue;
                }
                let c = sel
                    .elements()
                    .iter()
                    .map(|&e| model.mesh().solid_centroid(e as usize))
                    .min_by(|a, b| d2(*a, p.sensors[k]).total_cmp(&d2(*b, p.sensors[k])))
                    .expect("the selection is not empty");
                self.log.push(LogRecord {
                    status: Status::Warning,
                    message: format!(
                        "sensor {name} at {:?} mm is in no brain element of this mesh: placed at the centre {:?} mm of the nearest one",
                        p.sensors[k].map(|x| x * 1e3),
                        c.map(|x| x * 1e3)
                    ),
                });
                placed.push(Sensor::new(*name, c));
            }
            sensors = Some(
                SensorSet::locate(placed, model.mesh(), &sel)
                    .map_err(|e| CosimError::Setup(format!("sensors: {e}")))?,
            );
        }
        let scratch = model.scratch();
        Ok(Built {
            tracker,
            sensors,
            params: p.clone(),
            scratch,
            pool,
            initial,
            skull_nodes,
            skull_mass,
            brain_elements,
            patch_nodes: patch.nodes,
            patch_weights: patch.weights,
            site,
            wave,
            added_mass_percent,
            model,
        })
    }

    #[allow(clippy::type_complexity)]
    fn load_inputs(
        &self,
        p: &Parameters,
    ) -> Result<
        (
            StructureTable,
            MaterialLibrary,
            LabelVolume,
            Option<LabelVolume>,
        ),
        CosimError,
    > {
        mesh_method(p.mesh_method)?;
        mesh_order(p.mesh_order, p.mesh_method)?;
        let (table, library, default) = match &self.resources {
            Some(dir) => {
                let sp = dir.join("structures.json");
                let table = StructureTable::from_file(&sp).map_err(|e| CosimError::Resource {
                    path: sp.display().to_string(),
                    reason: e.to_string(),
                })?;
                let mp = dir.join("materials.json");
                let library =
                    MaterialLibrary::from_file(&mp).map_err(|e| CosimError::Resource {
                        path: mp.display().to_string(),
                        reason: e.to_string(),
                    })?;
                let default = if p.label_volume.is_empty() {
                    Some((
                        read_resource_labels(&dir.join("default_head.nii.gz"))?,
                        read_resource_labels(&dir.join("default_head_compartments.nii.gz"))?,
                    ))
                } else {
                    None
                };
                (table, library, default)
            }
            None => {
                let default = if p.label_volume.is_empty() {
                    Some(anatomy::default_head().map_err(|e| CosimError::Resource {
                        path: "<embedded default head>".into(),
                        reason: e.to_string(),
                    })?)
                } else {
                    None
                };
                (
                    StructureTable::default_table(),
                    MaterialLibrary::default(),
                    default,
                )
            }
        };
        let (labels, compartments) = match default {
            Some((l, c)) => (l, Some(c)),
            None => (read_resource_labels(Path::new(&p.label_volume))?, None),
        };
        Ok((table, library, labels, compartments))
    }

    fn update_outputs(&mut self) {
        let (Some(b), Some(s)) = (self.built.as_mut(), self.snap.solver.as_ref()) else {
            return;
        };
        let x0 = &b.model.mesh().nodes;
        let m = b.model.mass();
        let (mut pos, mut vel, mut acc) = ([0.0; 3], [0.0; 3], [0.0; 3]);
        let fi = b.scratch.internal();
        let started = s.step > 0;
        for &n in &b.skull_nodes {
            let n = n as usize;
            for c in 0..3 {
                pos[c] += m[n] * (x0[n][c] + s.displacement[n][c]);
                vel[c] += m[n] * s.velocity[n][c];
                if started {
                    acc[c] -= fi[n][c];
                }
            }
        }
        if started {
            // The external forces of the last step are still in the scratch buffer.
            let fe = b.scratch.external_mut();
            for &n in &b.skull_nodes {
                for c in 0..3 {
                    acc[c] += fe[n as usize][c];
                }
            }
        }
        for c in 0..3 {
            pos[c] /= b.skull_mass;
            vel[c] /= b.skull_mass;
            acc[c] /= b.skull_mass;
        }
        let (mut ipos, mut ivel) = ([0.0; 3], [0.0; 3]);
        for (&n, &w) in b.patch_nodes.iter().zip(&b.patch_weights) {
            let n = n as usize;
            for c in 0..3 {
                ipos[c] += w * (x0[n][c] + s.displacement[n][c]);
                ivel[c] += w * s.velocity[n][c];
            }
        }
        let (mut pmax, mut pmin) = (f64::NEG_INFINITY, f64::INFINITY);
        for &e in &b.brain_elements {
            let p = injury::metrics::pressure(&b.scratch.solid_stress(e as usize));
            pmax = pmax.max(p);
            pmin = pmin.min(p);
        }
        if b.brain_elements.is_empty() {
            (pmax, pmin) = (0.0, 0.0);
        }
        self.snap.outputs = Outputs {
            head_acceleration: acc,
            head_velocity: vel,
            head_position: pos,
            impact_position: ipos,
            impact_velocity: ivel,
            max_brain_pressure: pmax,
            min_brain_pressure: pmin,
            time_step: b.model.dt(),
            // The current added mass (variable mass scaling raises it as the mesh deforms).
            added_mass_percent: b
                .model
                .mass_scaling()
                .map_or(b.added_mass_percent, |r| 100.0 * r.added_fraction),
            energy_error_percent: s.energies.balance_error_percent(),
            steps: s.step,
            solver_time: s.time(),
            injured_percent: [0.0; 3],
            peak_mps: 0.0,
            csdm15: 0.0,
            sensor_pressure: [0.0; 4],
        };
        if let Some(t) = &b.tracker {
            let sum = t.summary();
            let o = &mut self.snap.outputs;
            o.injured_percent = [
                sum.pressure.percent,
                sum.strain.percent,
                sum.von_mises.percent,
            ];
            if sum.samples > 0 {
                o.peak_mps = sum.max_strain;
            }
            o.csdm15 = t.csdm(0.15);
            if let (Some(ss), true) = (&b.sensors, sum.samples > 0) {
                if let Ok(p) = ss.pressures(t) {
                    o.sensor_pressure.copy_from_slice(&p);
                }
            }
        }
    }
}

fn clamp_i32(n: u64) -> i32 {
    n.min(i32::MAX as u64) as i32
}

impl HeadSimulation {
    /// fmi2DoStep from `t` (s) over `h` (s); see the module doc. A solver failure is
    /// [`CosimError::SolverFailed`] (fmi2Discard): the instance goes to StepFailed, asks to
    /// terminate, keeps the outputs of the last successful communication point and
    /// reports `t` as the last successful time.
    pub fn do_step(&mut self, t: f64, h: f64) -> Result<(), CosimError> {
        self.guard(FmiFunction::DoStep)?;
        let r = self.step_inner(t, h);
        self.outcome(FmiFunction::DoStep, r)
    }

    fn step_inner(&mut self, t: f64, h: f64) -> Result<(), CosimError> {
        let (Some(b), Some(state)) = (self.built.as_mut(), self.snap.solver.as_mut()) else {
            return Err(CosimError::Step("the model is not initialised".into()));
        };
        let dt = b.model.dt();
        if !(h > 0.0 && h.is_finite()) {
            return Err(CosimError::Step(format!(
                "communication step size {h} s must be finite and > 0"
            )));
        }
        if !t.is_finite() {
            return Err(CosimError::Step(format!(
                "communication point {t} s is not finite"
            )));
        }
        let tol = COMM_TOLERANCE_STEPS * dt + 1e-12 * self.snap.time.abs();
        if (t - self.snap.time).abs() > tol {
            return Err(CosimError::Step(format!(
                "communication point {t} s is not the instance's time {} s (tolerance {tol:e} s)",
                self.snap.time
            )));
        }
        let t_end = t + h;
        if let Some(stop) = self.snap.stop_time {
            if t_end > stop + tol {
                return Err(CosimError::Step(format!(
                    "step to {t_end} s goes beyond the stop time {stop} s"
                )));
            }
        }
        // Steps of the current constant-Δt segment (from t0 at step segment_start).
        let target = ((t_end - state.t0) / dt + COMM_TOLERANCE_STEPS).floor();
        let target = state.segment_start + if target > 0.0 { target as u64 } else { 0 };
        let steps = target.saturating_sub(state.step);
        // Record the overpressure from the solver time of the first step using it.
        let p_in = self.snap.inputs.blast_pressure;
        let t_from = state.time();
        let hist = &mut self.snap.pressure_history;
        match hist.last_mut() {
            Some(last) if last.0 == t_from => last.1 = p_in,
            Some(last) if last.1 == p_in => {}
            None if p_in == 0.0 => {}
            _ => hist.push((t_from, p_in)),
        }
        let hist = &self.snap.pressure_history[..];
        let force = self.snap.inputs.force;
        let blast = !hist.is_empty();
        let every = self.snap.params.injury_sample_interval.max(1) as u64;
        let Built {
            model,
            scratch,
            pool,
            patch_nodes,
            patch_weights,
            wave,
            tracker,
            ..
        } = b;
        let result = pool.install(|| -> Result<(), String> {
            for _ in 0..steps {
                let tn = state.time();
                let fe = scratch.external_mut();
                fe.fill([0.0; 3]);
                for (&n, &w) in patch_nodes.iter().zip(patch_weights.iter()) {
                    let f = &mut fe[n as usize];
                    for c in 0..3 {
                        f[c] += w * force[c];
                    }
                }
                if blast {
                    wave.apply_with(tn, |tau| history_value(hist, tau), fe);
                }
                model.step(state, scratch).map_err(|e| e.to_string())?;
                if let Some(t) = tracker.as_mut() {
                    if state.step % every == 0 {
                        t.update(model, state, scratch)
                            .map_err(|e| format!("injury metrics: {e}"))?;
                    }
                }
            }
            model.check(state, scratch).map_err(|e| e.to_string())?;
            // The stable step of the deformed mesh: lower Δt for the next DoStep when it
            // fell below it.
            model
                .update_time_step(state)
                .map(|_| ())
                .map_err(|e| e.to_string())
        });
        if let Err(e) = result {
            self.snap.terminate_requested = true;
            self.snap.last_successful_time = t;
            return Err(CosimError::SolverFailed {
                from: t,
                message: e,
            });
        }
        self.snap.injury = tracker.as_ref().map(|t| t.state().clone());
        self.snap.time = t_end;
        self.snap.last_successful_time = t_end;
        self.update_outputs();
        Ok(())
    }

    /// fmi2Terminate.
    pub fn terminate(&mut self) -> Result<(), CosimError> {
        self.guard(FmiFunction::Terminate)?;
        self.snap.state = FmiState::Terminated;
        Ok(())
    }

    /// fmi2Reset: back to Instantiated with the start values (the built model is kept and
    /// reused if the same parameters are initialised again).
    pub fn reset(&mut self) -> Result<(), CosimError> {
        self.guard(FmiFunction::Reset)?;
        self.snap = fresh_snapshot();
        self.event("reset to the start values".into());
        Ok(())
    }

    /// fmi2GetStatus-family query: whether the slave asks to terminate (after a Discard).
    pub fn terminate_requested(&self) -> bool {
        self.snap.terminate_requested
    }

    /// The last time up to which the simulation succeeded (fmi2LastSuccessfulTime, s).
    pub fn last_successful_time(&self) -> f64 {
        self.snap.last_successful_time
    }

    fn variable(vr: u32, ty: VarType) -> Result<&'static Variable, CosimError> {
        variables::lookup(vr, ty).ok_or(CosimError::UnknownVariable { vr, ty })
    }

    /// Checks that `v` may be set in the current state.
    fn settable(&self, v: &Variable) -> Result<(), CosimError> {
        match v.causality {
            Causality::Output => Err(CosimError::NotSettable {
                name: v.name.into(),
                reason: "it is an output".into(),
            }),
            Causality::Parameter
                if !matches!(
                    self.snap.state,
                    FmiState::Instantiated | FmiState::InitializationMode
                ) =>
            {
                Err(CosimError::NotSettable {
                    name: v.name.into(),
                    reason: "it is a fixed parameter and the instance is initialised".into(),
                })
            }
            _ => Ok(()),
        }
    }

    fn check_bounds(v: &Variable, x: f64) -> Result<(), CosimError> {
        let bad = |reason: String| CosimError::InvalidValue {
            name: v.name.into(),
            value: x.to_string(),
            reason,
        };
        if !x.is_finite() {
            return Err(bad("must be finite".into()));
        }
        if v.min.is_some_and(|m| x < m) || v.max.is_some_and(|m| x > m) {
            return Err(bad(format!(
                "outside [{}, {}]",
                v.min.map_or("-inf".into(), |m| m.to_string()),
                v.max.map_or("inf".into(), |m| m.to_string())
            )));
        }
        Ok(())
    }

    /// fmi2SetReal: all values are checked first (unknown reference, output, fixed
    /// parameter after initialisation, NaN/inf, bounds), then all applied; on an error
    /// nothing is changed and the instance goes to Error.
    pub fn set_reals(&mut self, values: &[(u32, f64)]) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetReal)?;
        let r = values.iter().try_for_each(|&(vr, x)| {
            let v = Self::variable(vr, VarType::Real)?;
            self.settable(v)?;
            Self::check_bounds(v, x)
        });
        if r.is_ok() {
            for &(r, x) in values {
                self.apply_real(r, x);
            }
        }
        self.outcome(FmiFunction::SetReal, r)
    }

    fn apply_real(&mut self, r: u32, x: f64) {
        let p = &mut self.snap.params;
        let i = &mut self.snap.inputs;
        match r {
            vr::ELEMENT_SIZE => p.element_size = x,
            vr::PATCH_RADIUS => p.patch_radius = x,
            vr::BLAST_SPEED => p.blast_speed = x,
            vr::BLAST_REFLECTION => p.blast_reflection = x,
            vr::MASS_SCALING_TARGET => p.mass_scaling_target = x,
            vr::PRESSURE_THRESHOLD => p.thresholds[0] = x,
            vr::STRAIN_THRESHOLD => p.thresholds[1] = x,
            vr::VON_MISES_THRESHOLD => p.thresholds[2] = x,
            vr::BLAST_PRESSURE => i.blast_pressure = x,
            _ => {
                for (k, sv) in vr::SENSOR_POSITION.iter().enumerate() {
                    if let Some(a) = sv.iter().position(|&x| x == r) {
                        p.sensors[k][a] = x;
                    }
                }
                for k in 0..3 {
                    if r == vr::IMPACT_SITE[k] {
                        p.impact_site[k] = x;
                    } else if r == vr::BLAST_DIRECTION[k] {
                        p.blast_direction[k] = x;
                    } else if r == vr::FORCE[k] {
                        i.force[k] = x;
                    }
                }
            }
        }
    }

    /// fmi2SetInteger (as [`Self::set_reals`]).
    pub fn set_integers(&mut self, values: &[(u32, i32)]) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetInteger)?;
        let r = values.iter().try_for_each(|&(vr, x)| {
            let v = Self::variable(vr, VarType::Integer)?;
            self.settable(v)?;
            Self::check_bounds(v, x as f64)
        });
        if r.is_ok() {
            for &(r, x) in values {
                match r {
                    vr::MESH_METHOD => self.snap.params.mesh_method = x,
                    vr::MESH_ORDER => self.snap.params.mesh_order = x,
                    vr::THREADS => self.snap.params.threads = x,
                    vr::INJURY_SAMPLE_INTERVAL => self.snap.params.injury_sample_interval = x,
                    _ => {}
                }
            }
        }
        self.outcome(FmiFunction::SetInteger, r)
    }

    /// fmi2SetBoolean (as [`Self::set_reals`]).
    pub fn set_booleans(&mut self, values: &[(u32, bool)]) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetBoolean)?;
        let r = values.iter().try_for_each(|&(vr, _)| {
            let v = Self::variable(vr, VarType::Boolean)?;
            self.settable(v)
        });
        if r.is_ok() {
            for &(r, x) in values {
                if r == vr::MERGE_BRAIN {
                    self.snap.params.merge_brain = x;
                }
            }
        }
        self.outcome(FmiFunction::SetBoolean, r)
    }

    /// fmi2SetString (as [`Self::set_reals`]).
    pub fn set_strings(&mut self, values: &[(u32, &str)]) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetString)?;
        let r = values.iter().try_for_each(|&(vr, _)| {
            let v = Self::variable(vr, VarType::String)?;
            self.settable(v)
        });
        if r.is_ok() {
            for &(r, x) in values {
                if r == vr::LABEL_VOLUME {
                    self.snap.params.label_volume = x.to_string();
                }
            }
        }
        self.outcome(FmiFunction::SetString, r)
    }

    /// fmi2GetReal of one value reference.
    pub fn get_real(&mut self, r: u32) -> Result<f64, CosimError> {
        self.guard(FmiFunction::GetReal)?;
        let res = Self::variable(r, VarType::Real).map(|_| self.real_value(r));
        self.outcome(FmiFunction::GetReal, res)
    }

    fn real_value(&self, r: u32) -> f64 {
        let p = &self.snap.params;
        let i = &self.snap.inputs;
        let o = &self.snap.outputs;
        let three = |a: [u32; 3], v: [f64; 3]| a.iter().position(|&x| x == r).map(|k| v[k]);
        match r {
            vr::ELEMENT_SIZE => p.element_size,
            vr::PATCH_RADIUS => p.patch_radius,
            vr::BLAST_SPEED => p.blast_speed,
            vr::BLAST_REFLECTION => p.blast_reflection,
            vr::MASS_SCALING_TARGET => p.mass_scaling_target,
            vr::PRESSURE_THRESHOLD => p.thresholds[0],
            vr::STRAIN_THRESHOLD => p.thresholds[1],
            vr::VON_MISES_THRESHOLD => p.thresholds[2],
            vr::INJURED_PRESSURE => o.injured_percent[0],
            vr::INJURED_STRAIN => o.injured_percent[1],
            vr::INJURED_VON_MISES => o.injured_percent[2],
            vr::PEAK_MPS => o.peak_mps,
            vr::CSDM15 => o.csdm15,
            vr::BLAST_PRESSURE => i.blast_pressure,
            vr::MAX_BRAIN_PRESSURE => o.max_brain_pressure,
            vr::MIN_BRAIN_PRESSURE => o.min_brain_pressure,
            vr::TIME_STEP => o.time_step,
            vr::ADDED_MASS => o.added_mass_percent,
            vr::ENERGY_ERROR => o.energy_error_percent,
            vr::SOLVER_TIME => o.solver_time,
            _ => (0..4)
                .find_map(|k| three(vr::SENSOR_POSITION[k], p.sensors[k]))
                .or_else(|| {
                    vr::SENSOR_PRESSURE
                        .iter()
                        .position(|&x| x == r)
                        .map(|k| o.sensor_pressure[k])
                })
                .or_else(|| three(vr::IMPACT_SITE, p.impact_site))
                .or_else(|| three(vr::BLAST_DIRECTION, p.blast_direction))
                .or_else(|| three(vr::FORCE, i.force))
                .or_else(|| three(vr::HEAD_ACCELERATION, o.head_acceleration))
                .or_else(|| three(vr::HEAD_VELOCITY, o.head_velocity))
                .or_else(|| three(vr::HEAD_POSITION, o.head_position))
                .or_else(|| three(vr::IMPACT_POSITION, o.impact_position))
                .or_else(|| three(vr::IMPACT_VELOCITY, o.impact_velocity))
                .unwrap_or(f64::NAN),
        }
    }

    /// fmi2GetInteger of one value reference.
    pub fn get_integer(&mut self, r: u32) -> Result<i32, CosimError> {
        self.guard(FmiFunction::GetInteger)?;
        let res = Self::variable(r, VarType::Integer).map(|_| match r {
            vr::MESH_METHOD => self.snap.params.mesh_method,
            vr::MESH_ORDER => self.snap.params.mesh_order,
            vr::THREADS => self.snap.params.threads,
            vr::INJURY_SAMPLE_INTERVAL => self.snap.params.injury_sample_interval,
            _ => clamp_i32(self.snap.outputs.steps),
        });
        self.outcome(FmiFunction::GetInteger, res)
    }

    /// fmi2GetBoolean of one value reference.
    pub fn get_boolean(&mut self, r: u32) -> Result<bool, CosimError> {
        self.guard(FmiFunction::GetBoolean)?;
        let res = Self::variable(r, VarType::Boolean).map(|_| self.snap.params.merge_brain);
        self.outcome(FmiFunction::GetBoolean, res)
    }

    /// fmi2GetString of one value reference.
    pub fn get_string(&mut self, r: u32) -> Result<String, CosimError> {
        self.guard(FmiFunction::GetString)?;
        let res = Self::variable(r, VarType::String).map(|_| self.snap.params.label_volume.clone());
        self.outcome(FmiFunction::GetString, res)
    }

    /// fmi2GetFMUstate: a copy of everything that evolves.
    pub fn get_fmu_state(&mut self) -> Result<Snapshot, CosimError> {
        self.guard(FmiFunction::GetFMUstate)?;
        Ok(self.snap.clone())
    }

    /// fmi2SetFMUstate: restores `s` (rebuilding the model first if its parameters differ
    /// from the built one's); the continuation is bit-identical to the original run.
    pub fn set_fmu_state(&mut self, s: &Snapshot) -> Result<(), CosimError> {
        self.guard(FmiFunction::SetFMUstate)?;
        let r = self.restore(s);
        self.outcome(FmiFunction::SetFMUstate, r)
    }

    fn restore(&mut self, s: &Snapshot) -> Result<(), CosimError> {
        if let Some(st) = &s.solver {
            self.ensure_built(&s.params)?;
            let b = self.built.as_mut().expect("built above");
            let m = b.model.mesh();
            if st.displacement.len() != m.nodes.len()
                || st.hex_points.len() != m.hex.len()
                || st.tet_points.len() != m.tet.len()
            {
                return Err(CosimError::Snapshot(format!(
                    "state of {} nodes, {} hexahedra and {} tetrahedra does not fit the model of {} nodes, {} hexahedra and {} tetrahedra",
                    st.displacement.len(),
                    st.hex_points.len(),
                    st.tet_points.len(),
                    m.nodes.len(),
                    m.hex.len(),
                    m.tet.len()
                )));
            }
            // The model takes the snapshot's step (lowered as its mesh deformed, or not yet)
            // and the masses of its run-time mass scaling.
            b.model
                .adopt_state(&mut st.clone())
                .map_err(|e| CosimError::Snapshot(e.to_string()))?;
            // Fresh buffers: the failure records of a failed run must not survive.
            b.scratch = b.model.scratch();
            match (b.tracker.as_mut(), &s.injury) {
                (Some(t), Some(st)) => t
                    .restore(st.clone())
                    .map_err(|e| CosimError::Snapshot(e.to_string()))?,
                (Some(t), None) => t.reset(),
                (None, _) => {}
            }
        }
        self.snap = s.clone();
        self.event(format!(
            "FMU state restored at t = {} s ({:?})",
            s.time, s.state
        ));
        Ok(())
    }

    /// Serialises a snapshot (fmi2SerializeFMUstate); the state check is the caller's
    /// (fmi2SerializedFMUstateSize and fmi2SerializeFMUstate both call it).
    pub fn serialize_fmu_state(
        &mut self,
        f: FmiFunction,
        s: &Snapshot,
    ) -> Result<Vec<u8>, CosimError> {
        self.guard(f)?;
        let r = s.to_bytes();
        self.outcome(f, r)
    }

    /// fmi2DeSerializeFMUstate: decodes a blob into a snapshot (restore it with
    /// [`Self::set_fmu_state`]).
    pub fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<Snapshot, CosimError> {
        self.guard(FmiFunction::DeSerializeFMUstate)?;
        let r = Snapshot::from_bytes(bytes);
        self.outcome(FmiFunction::DeSerializeFMUstate, r)
    }

    /// A function this FMU does not provide: checks the state, then fmi2Error naming the
    /// capability flag.
    pub fn unsupported(&mut self, f: FmiFunction, reason: &str) -> Result<(), CosimError> {
        self.guard(f)?;
        let r = Err(CosimError::Unsupported {
            function: f,
            reason: reason.into(),
        });
        self.outcome(f, r)
    }

    /// A state check only (for the functions whose work is in the C ABI, such as
    /// fmi2SetDebugLogging and fmi2FreeFMUstate); an illegal call puts the instance into
    /// Error.
    pub fn check_call(&mut self, f: FmiFunction) -> Result<(), CosimError> {
        self.guard(f)
    }
}
