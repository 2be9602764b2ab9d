//! Running a [`ScenarioConfig`]: mesh the head, build the solver model with its loads,
//! step it while sampling the injury metrics, and write the results as they come.
//!
//! Sequence: every value of the configuration is checked first (nothing is meshed with a
//! bad threshold); the head is meshed, converted to the solver (Table A1 materials), the
//! sensors are located in the brain (a sensor outside it is an error before any step), and
//! the loads are placed. The solver then advances in chunks of whole time steps: the
//! injury metrics are sampled every `sample` steps (≈ 10 µs, so that running peaks are not
//! missed between output rows), the CSV rows are written every output interval (each row
//! flushed at once), and a VTU frame every VTU interval. A solver failure ends the loop:
//! every file written so far stays valid, and the summary says where and why it stopped.
//!
//! Time: t_n = t0 + n Δt exactly (integer step counter); an output interval is rounded to a
//! whole number of steps (at least one), so the rows fall on solver steps.
//!
//! **Mixed tet4/tet10 meshes** (`mesh.quadratic`): the solver numbers its solid elements
//! hexahedra, tetrahedra, then quadratic tetrahedra, so every element index the runner
//! hands on (the brain selection, the skull's node set, the VTU cell data, the structure
//! named in a failure) goes through [`Case::solver_structure`], not the mesher's order. An
//! exterior facet of a quadratic element carries its loads on its three mid-edge nodes
//! (A/3 each, the consistent load of a uniform pressure on a straight 6-node triangle;
//! corners nothing): the force patch and the blast wave through their `new_quadratic`
//! forms, the impactor's pad through [`Impactor::new_quadratic`] (the mid-edge nodes are
//! its contact nodes with those tributary areas), so a quadratic scalp (`"all"`) is struck
//! as the linear one is; with `"paper"` the scalp stays linear and nothing changes there.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::config::{HeadSource, LoadSpec, ScenarioConfig};
use super::history::{Column, History};
use super::ScenarioError;
use crate::anatomy::{default_head, StructureTable};
use crate::image::{read_labels, LabelVolume};
use crate::injury::kinematics::{hic, STANDARD_GRAVITY};
use crate::injury::kinematics::{SkullKinematics, SkullSample};
use crate::injury::sensors::{default_sensors, Sensor, SensorSet};
use crate::injury::{
    Criterion, Field, InjurySummary, InjuryTracker, Selection, Thresholds, TrackerOptions,
};
use crate::material::MaterialLibrary;
use crate::mesh::{build_mesh, Mesh as FeMesh, Solids};
use crate::solver::contact::{impact_site, Impactor, ImpactorFace, PadLaw};
use crate::solver::loads::{
    facet_midsides, ForceHistory, ForcePatch, IncidentWave, PressureHistory,
};
use crate::solver::Tet10Formulation;
use crate::solver::{
    from_mesh, gas_free_quadratic, solver_structure, MassScaling, Model, SolverConfig, SolverState,
};

/// How to run: where to write, and whether to show progress.
#[derive(Clone, Debug)]
pub struct RunOptions {
    /// Output folder (created if needed).
    pub out_dir: PathBuf,
    /// No progress bar and no messages on stderr.
    pub quiet: bool,
    /// Injury sampling interval, s (rounded to whole steps, at least one).
    pub sample_interval: f64,
}

impl RunOptions {
    /// Writes into `out_dir`, with progress, sampling the injury metrics every 10 µs.
    pub fn new(out_dir: impl Into<PathBuf>) -> Self {
        Self {
            out_dir: out_dir.into(),
            quiet: false,
            sample_interval: 10e-6,
        }
    }
}

/// A prepared case: the mesh, the solver model at rest with its loads, the injury tracker
/// and the sensors, ready to step.
pub struct Case {
    /// The configuration it was made from.
    pub config: ScenarioConfig,
    /// The structure table.
    pub table: StructureTable,
    /// The finite-element mesh (sets, surfaces, structure per element).
    pub mesh: FeMesh,
    /// Structure id of every solver solid element in the solver's order (hexahedra,
    /// tetrahedra, quadratic tetrahedra: [`solver_structure`]); the order of the tracker's
    /// selection, the kinematics, the VTU cell data and the failure messages. Equal to
    /// `mesh.structure` unless the mesh is of mixed order.
    pub solver_structure: Vec<u8>,
    /// Mid-edge nodes of each exterior facet of a mixed-order mesh (`facet_midsides` of
    /// `mesh.exterior`; `None` for a facet of a linear element; empty for a linear mesh):
    /// a quadratic facet's loads and contact go to these nodes.
    pub exterior_midsides: Vec<Option<[u32; 3]>>,
    /// Mesh quality and fidelity lines for the report.
    pub mesh_report: Vec<String>,
    /// Material key of each solver material.
    pub material_keys: Vec<String>,
    /// The solver model (with the impactor, if any).
    pub model: Model,
    /// The solver state at rest.
    pub state: SolverState,
    /// Prescribed-force patches.
    pub patches: Vec<ForcePatch>,
    /// Incident blast waves.
    pub waves: Vec<IncidentWave>,
    /// The impact site (m), for an impactor or a force patch.
    pub impact_site: Option<[f64; 3]>,
    /// Unit direction of the impact, if any.
    pub impact_direction: Option<[f64; 3]>,
    /// The injury tracker over the brain.
    pub tracker: InjuryTracker,
    /// The sensors, located in the brain.
    pub sensors: SensorSet,
    /// The skull kinematics probe.
    pub kinematics: SkullKinematics,
    /// Total mass of the model, kg.
    pub mass: f64,
}

fn unit(d: [f64; 3]) -> [f64; 3] {
    let n = crate::geom::norm(d);
    d.map(|c| c / n)
}

fn load_head(source: &HeadSource) -> Result<(LabelVolume, Option<LabelVolume>), ScenarioError> {
    match source {
        HeadSource::Default => {
            let (l, c) = default_head()?;
            Ok((l, Some(c)))
        }
        HeadSource::Files {
            labels,
            compartments,
        } => {
            let l = read_labels(labels)?;
            let c = compartments.as_ref().map(read_labels).transpose()?;
            Ok((l, c))
        }
    }
}

impl Case {
    /// Prepares `config` (validated first): meshing, conversion, loads, sensors, tracker.
    pub fn prepare(config: &ScenarioConfig) -> Result<Self, ScenarioError> {
        config.validate()?;
        let table = StructureTable::default_table();
        let library = MaterialLibrary::default();
        // Names the injury selection and the sensors refer to are checked before meshing.
        let brain_keys: Vec<String> = match &config.brain {
            Some(b) => b.clone(),
            None => Selection::BRAIN.iter().map(|s| s.to_string()).collect(),
        };
        for k in &brain_keys {
            if table.by_key(k).is_none() {
                return Err(ScenarioError::InvalidOption {
                    name: "brain".into(),
                    reason: format!("unknown structure key '{k}' (not in the structure table)"),
                });
            }
        }
        // Recorded force histories are read (and checked) before anything is meshed.
        let mut recorded = Vec::new();
        for load in &config.loads {
            if let LoadSpec::Force {
                csv: Some(path), ..
            } = load
            {
                recorded.push(ForceHistory::from_csv(path)?);
            }
        }
        let mut recorded = recorded.into_iter();
        let (labels, compartments) = load_head(&config.head)?;
        // Quadratic requests keep gas-filled structures linear (a mechanism otherwise,
        // `solver::gas_free_quadratic`); explicit keys are meshed as asked.
        let mut mesh_options = config.mesh.clone();
        let mut gas_note = None;
        if !mesh_options.quadratic.is_empty() {
            let (q, gas) = gas_free_quadratic(&mesh_options.quadratic, &table, &library);
            mesh_options.quadratic = q;
            if !gas.is_empty() {
                gas_note = Some(format!(
                    "kept linear in mesh.quadratic (a gas: no shear stiffness, quadratic elements would be a mechanism): {}",
                    gas.join(", ")
                ));
            }
        }
        let (mesh, report) = build_mesh(&labels, compartments.as_ref(), &table, &mesh_options)?;
        let input = from_mesh(&mesh, &library, &table)?;
        let kind = match &mesh.solids {
            Solids::Tet10(mixed) => {
                let nq = mixed.midside.iter().filter(|m| m.is_some()).count();
                format!(
                    "mixed tet4/tet10 ({} tet4, {nq} tet10, {})",
                    mixed.corners.len() - nq,
                    match config.tet10 {
                        Tet10Formulation::Composite => "composite, corner pressure",
                        Tet10Formulation::CompositeNodal => "composite, nodal pressure",
                        Tet10Formulation::NodalPressure => "P2/P1",
                        Tet10Formulation::ElementPressure => "P2/P0",
                    }
                )
            }
            s => s.kind().to_string(),
        };
        let mut mesh_report = vec![format!(
            "{} {} elements, {} nodes, {} exterior facets, {} membrane shells ({} simulated, {} skipped)",
            mesh.solids.len(),
            kind,
            mesh.nodes.len(),
            mesh.exterior.len(),
            mesh.shells.len(),
            input.summary.shell_count(),
            input.summary.skipped_shell_count()
        )];
        mesh_report.extend(report.warnings.iter().map(|w| format!("mesh warning: {w}")));
        mesh_report.extend(gas_note);
        mesh_report.extend(
            input
                .summary
                .skip_reasons
                .iter()
                .map(|(k, r)| format!("membrane {k} not simulated: {r}")),
        );
        let material_keys = input.material_keys.clone();
        let mut solver = SolverConfig {
            mass_scaling: config.mass_scaling_dt.map(|dt| MassScaling {
                variable: config.mass_scaling_variable,
                ..MassScaling::to_target(dt)
            }),
            tet10: config.tet10,
            ..SolverConfig::default()
        };
        // The nodal masses (for the mass centre that locates the impact sites).
        let (probe, _) = input.clone().into_model(solver.clone())?;
        let mass_vec = probe.mass().to_vec();
        drop(probe);
        let mass: f64 = mass_vec.iter().sum();
        // A quadratic exterior facet carries its loads and contact on its mid-edge nodes.
        let midsides = match &mesh.solids {
            Solids::Tet10(mixed) => facet_midsides(&mesh.exterior, mixed)?,
            _ => Vec::new(),
        };
        let site_for =
            |dir: [f64; 3], given: Option<[f64; 3]>| -> Result<[f64; 3], ScenarioError> {
                match given {
                    Some(p) => Ok(p),
                    None => Ok(impact_site(
                        &mesh.nodes,
                        &mesh.exterior,
                        &mass_vec,
                        dir,
                        config.mesh.element_size,
                    )?
                    .point),
                }
            };
        let mut patches = Vec::new();
        let mut waves = Vec::new();
        let (mut impact_site_pt, mut impact_direction) = (None, None);
        for load in &config.loads {
            match load {
                LoadSpec::Impactor {
                    mass: m,
                    speed,
                    direction,
                    pad,
                    sphere_radius,
                    site,
                } => {
                    if solver.impactor.is_some() {
                        return Err(ScenarioError::InvalidOption {
                            name: "loads".into(),
                            reason: "only one impactor per case".into(),
                        });
                    }
                    let d = unit(*direction);
                    let s = site_for(d, *site)?;
                    let pad = pad.map_or_else(PadLaw::nahum, |p| PadLaw {
                        modulus: p.modulus,
                        thickness: p.thickness,
                        exponent: p.exponent,
                        damping: p.damping,
                    });
                    let (face, position) = place_face(&mesh, &midsides, d, s, *sphere_radius);
                    let imp = Impactor::new_quadratic(
                        *m,
                        position,
                        d.map(|c| c * speed),
                        face,
                        pad,
                        &mesh.nodes,
                        &mesh.exterior,
                        &midsides,
                    )?;
                    solver.impactor = Some(imp);
                    impact_site_pt = Some(s);
                    impact_direction = Some(d);
                }
                LoadSpec::Force {
                    csv,
                    peak,
                    duration,
                    direction,
                    radius,
                    site,
                } => {
                    let d = unit(*direction);
                    let s = site_for(d, *site)?;
                    let history = match (csv, peak, duration) {
                        (Some(_), _, _) => recorded.next().ok_or_else(|| {
                            ScenarioError::Internal("recorded force history missing".into())
                        })?,
                        (None, Some(p), Some(t)) => {
                            ForceHistory::half_sine(d.map(|c| c * p), 0.0, *t)?
                        }
                        _ => {
                            return Err(ScenarioError::Internal(
                                "force load without a history passed validation".into(),
                            ))
                        }
                    };
                    patches.push(ForcePatch::new_quadratic(
                        &mesh.nodes,
                        &mesh.exterior,
                        &midsides,
                        s,
                        *radius,
                        history,
                    )?);
                    impact_site_pt = Some(s);
                    impact_direction = Some(d);
                }
                LoadSpec::Blast {
                    peak,
                    duration,
                    decay,
                    speed,
                    direction,
                    reflection,
                } => {
                    let d = unit(*direction);
                    // The wave's reference plane through the most upstream exterior node:
                    // the wave reaches the head at t = 0.
                    let first = upstream_point(&mesh, d);
                    let history = PressureHistory::friedlander(*peak, *duration, *decay)?;
                    waves.push(IncidentWave::new_quadratic(
                        &mesh.exterior,
                        &midsides,
                        &mesh.nodes,
                        history,
                        first,
                        d,
                        *speed,
                        *reflection,
                    )?);
                }
            }
        }
        let (model, state) = input.into_model(solver)?;
        if let Some(r) = model.mass_scaling() {
            mesh_report.extend(
                r.warnings
                    .iter()
                    .map(|w| format!("mass scaling warning: {w}")),
            );
        }
        // Selections and kinematics index solver elements: structure in solver order.
        let sstruct = solver_structure(&mesh);
        let selection = Selection::by_structure(&sstruct, &table, &brain_keys)?;
        let options = TrackerOptions {
            thresholds: Thresholds::new(
                config.thresholds.pressure,
                config.thresholds.strain,
                config.thresholds.von_mises,
            )?,
            ..TrackerOptions::default()
        };
        let sensor_specs: Vec<Sensor> = match &config.sensors {
            Some(s) => s.iter().map(|s| Sensor::new(&s.name, s.position)).collect(),
            None => default_sensors(),
        };
        let sensors = SensorSet::locate(sensor_specs, model.mesh(), &selection)?;
        let tracker = InjuryTracker::new(&model, selection, options)?;
        let kinematics = SkullKinematics::skull(&model, &sstruct, &table)?;
        Ok(Self {
            config: config.clone(),
            table,
            mesh,
            solver_structure: sstruct,
            exterior_midsides: midsides,
            mesh_report,
            material_keys,
            model,
            state,
            patches,
            waves,
            impact_site: impact_site_pt,
            impact_direction,
            tracker,
            sensors,
            kinematics,
            mass,
        })
    }
}

/// The nodes that can touch the impactor: every exterior facet's corners and, on a
/// quadratic facet, its mid-edge nodes.
fn surface_nodes<'a>(
    mesh: &'a FeMesh,
    midsides: &'a [Option<[u32; 3]>],
) -> impl Iterator<Item = u32> + 'a {
    mesh.exterior
        .iter()
        .flat_map(|f| f.nodes.iter().copied())
        .chain(midsides.iter().flatten().flat_map(|m| m.iter().copied()))
}

/// The most upstream exterior node along `d` (minimum x · d).
fn upstream_point(mesh: &FeMesh, d: [f64; 3]) -> [f64; 3] {
    let mut best = ([0.0; 3], f64::INFINITY);
    for f in &mesh.exterior {
        for &n in &f.nodes {
            let x = mesh.nodes[n as usize];
            let s = crate::geom::dot(x, d);
            if s < best.1 {
                best = (x, s);
            }
        }
    }
    best.0
}

/// The impactor's face placed so that it just touches the head and nothing penetrates it:
/// a flat face normal to `d` through the most protruding exterior node along −d, or a
/// sphere of radius `r` on the line through the site along `d`, backed off until no
/// exterior node (mid-edge nodes of quadratic facets included) is inside it.
fn place_face(
    mesh: &FeMesh,
    midsides: &[Option<[u32; 3]>],
    d: [f64; 3],
    site: [f64; 3],
    r: Option<f64>,
) -> (ImpactorFace, [f64; 3]) {
    use crate::geom::{dist, dot};
    match r {
        None => {
            // Plane point: the site moved back along −d to the most protruding node.
            let smin = surface_nodes(mesh, midsides)
                .map(|n| dot(mesh.nodes[n as usize], d))
                .fold(f64::INFINITY, f64::min);
            let back = dot(site, d) - smin;
            (
                ImpactorFace::Flat { normal: d },
                [
                    site[0] - back * d[0],
                    site[1] - back * d[1],
                    site[2] - back * d[2],
                ],
            )
        }
        Some(r) => {
            let mut c = [site[0] - r * d[0], site[1] - r * d[1], site[2] - r * d[2]];
            for _ in 0..100 {
                let g = surface_nodes(mesh, midsides)
                    .map(|n| r - dist(mesh.nodes[n as usize], c))
                    .fold(f64::NEG_INFINITY, f64::max);
                if g <= 1e-12 {
                    break;
                }
                c = [c[0] - g * d[0], c[1] - g * d[1], c[2] - g * d[2]];
            }
            (ImpactorFace::Sphere { radius: r }, c)
        }
    }
}

/// Peak of one sensor's pressure history.
#[derive(Clone, Debug, Serialize)]
pub struct SensorPeak {
    /// Sensor name.
    pub name: String,
    /// Position, m.
    pub position: [f64; 3],
    /// Largest pressure, Pa, and its time, s.
    pub max: (f64, f64),
    /// Smallest pressure, Pa, and its time, s.
    pub min: (f64, f64),
}

/// What a run did and found (written as `summary.json`).
#[derive(Clone, Debug, Serialize)]
pub struct RunSummary {
    /// Case name.
    pub name: String,
    /// Output folder.
    pub out_dir: PathBuf,
    /// Element kind and count, node count.
    pub mesh: String,
    /// Solid elements.
    pub elements: usize,
    /// Initial time step, s.
    pub dt: f64,
    /// Time step at the end, s (smaller than `dt` when the deforming mesh's stable step
    /// fell below it).
    pub dt_end: f64,
    /// How many times the step was lowered ([`crate::solver::Model::update_time_step`]).
    pub dt_changes: u32,
    /// Steps taken.
    pub steps: u64,
    /// Simulated time reached, s.
    pub time: f64,
    /// End time asked for, s.
    pub end_time: f64,
    /// Why the run stopped early (the solver's error), if it did.
    pub stopped: Option<String>,
    /// Head (model) mass, kg, and mass added by mass scaling, %.
    pub mass: f64,
    /// Added mass at the end, % of the model mass (variable mass scaling raises it during
    /// the run as the mesh deforms).
    pub added_mass_percent: f64,
    /// Added mass at set-up, % of the model mass.
    pub added_mass_percent_setup: f64,
    /// Wall time of the stepping loop, s, and of the whole run (meshing included), s.
    pub wall_time_loop: f64,
    /// Whole run, s.
    pub wall_time_total: f64,
    /// Share of the loop spent on injury sampling and outputs, %.
    pub tracking_share_percent: f64,
    /// Element-cycles per second (elements × steps / loop wall time).
    pub element_cycles_per_second: f64,
    /// Worker threads.
    pub threads: usize,
    /// Sensor peaks.
    pub sensors: Vec<SensorPeak>,
    /// Injury metrics at the end.
    pub injury: InjurySummary,
    /// Peak resultant contact/applied force, N, and its time, s.
    pub peak_force: (f64, f64),
    /// Impulse delivered to the head, N·s (∫F dt of the contact or patch force).
    pub impulse: [f64; 3],
    /// Head momentum change, N·s (Σ m v at the end).
    pub momentum: [f64; 3],
    /// Peak skull CG acceleration, m/s², and its time, s.
    pub peak_acceleration: (f64, f64),
    /// HIC15 and HIC36.
    pub hic: (f64, f64),
    /// Largest energy balance error over the output times, %.
    pub max_energy_error_percent: f64,
    /// Files written.
    pub files: Vec<PathBuf>,
}

/// Runs `config` into `opts.out_dir` (see the module doc) on a thread pool of
/// `config.threads` workers (0: all cores) owned by this run.
pub fn run(config: &ScenarioConfig, opts: &RunOptions) -> Result<RunSummary, ScenarioError> {
    let start = Instant::now();
    config.validate()?;
    if !(opts.sample_interval > 0.0 && opts.sample_interval.is_finite()) {
        return Err(ScenarioError::InvalidOption {
            name: "sample interval".into(),
            reason: format!("{} s must be finite and > 0", opts.sample_interval),
        });
    }
    std::fs::create_dir_all(&opts.out_dir).map_err(|e| ScenarioError::io(&opts.out_dir, e))?;
    let threads = if config.threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        config.threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| ScenarioError::Internal(format!("thread pool: {e}")))?;
    pool.install(|| run_in_pool(config, opts, threads, start))
}

fn fmt_ms(t: f64) -> String {
    format!("{:.3} ms", t * 1e3)
}

pub(crate) struct Histories {
    pub(crate) sensors: History,
    pub(crate) injury: History,
    pub(crate) kinematics: History,
    pub(crate) loads: History,
    pub(crate) energy: History,
}

fn open_histories(dir: &Path, sensors: &[String]) -> Result<Histories, ScenarioError> {
    let c = |n: &str, u: &str| Column::new(n, u);
    Ok(Histories {
        sensors: History::create(
            &dir.join("sensors.csv"),
            sensors
                .iter()
                .map(|s| Column::new(format!("pressure {s}"), "Pa"))
                .collect(),
        )?,
        injury: History::create(
            &dir.join("injury.csv"),
            vec![
                c("injured pressure", "%"),
                c("injured strain", "%"),
                c("injured von_mises", "%"),
                c("injured pressure volume", "mL"),
                c("injured strain volume", "mL"),
                c("injured von_mises volume", "mL"),
                c("CSDM15", "1"),
                c("CSDM25", "1"),
                c("MPS95", "1"),
                c("max MPS", "1"),
                c("max pressure", "Pa"),
                c("min pressure", "Pa"),
                c("max von_mises", "Pa"),
            ],
        )?,
        kinematics: History::create(
            &dir.join("kinematics.csv"),
            vec![
                c("skull cg x", "m"),
                c("skull cg y", "m"),
                c("skull cg z", "m"),
                c("skull cg vx", "m/s"),
                c("skull cg vy", "m/s"),
                c("skull cg vz", "m/s"),
                c("skull cg ax", "m/s^2"),
                c("skull cg ay", "m/s^2"),
                c("skull cg az", "m/s^2"),
                c("skull cg acceleration", "g"),
                c("head momentum x", "N s"),
                c("head momentum y", "N s"),
                c("head momentum z", "N s"),
            ],
        )?,
        loads: History::create(
            &dir.join("loads.csv"),
            vec![
                c("force x", "N"),
                c("force y", "N"),
                c("force z", "N"),
                c("force", "N"),
                c("impactor displacement", "m"),
                c("impactor velocity", "m/s"),
                c("contact area", "m^2"),
            ],
        )?,
        energy: History::create(
            &dir.join("energy.csv"),
            vec![
                c("kinetic", "J"),
                c("internal", "J"),
                c("hourglass", "J"),
                c("external work", "J"),
                c("impactor kinetic", "J"),
                c("pad work", "J"),
                c("balance error", "%"),
                c("time step", "s"),
                c("added mass", "%"),
            ],
        )?,
    })
}

fn run_in_pool(
    config: &ScenarioConfig,
    opts: &RunOptions,
    threads: usize,
    start: Instant,
) -> Result<RunSummary, ScenarioError> {
    use crate::geom::{add, dot, norm};
    let dir = &opts.out_dir;
    let mut files = Vec::new();
    let cfg_path = dir.join("config.json");
    let text = serde_json::to_string_pretty(config)
        .map_err(|e| ScenarioError::Internal(format!("serialising the configuration: {e}")))?;
    std::fs::write(&cfg_path, text).map_err(|e| ScenarioError::io(&cfg_path, e))?;
    files.push(cfg_path);
    if !opts.quiet {
        eprintln!(
            "{}: meshing at {} mm…",
            config.name,
            config.mesh.element_size * 1e3
        );
    }
    let mut case = Case::prepare(config)?;
    let dt = case.model.dt();
    let added_mass_percent = case
        .model
        .mass_scaling()
        .map_or(0.0, |r| 100.0 * r.added_fraction);
    if !opts.quiet {
        eprintln!("  {}", case.mesh_report[0]);
        if case.mesh_report.len() > 1 {
            eprintln!(
                "  {} mesh and mass-scaling warnings (listed in report.txt)",
                case.mesh_report.len() - 1
            );
        }
        eprintln!(
            "  dt = {:.4} µs, added mass {:.3} %, {} brain elements, {} sensors",
            dt * 1e6,
            added_mass_percent,
            case.tracker.selection().len(),
            case.sensors.sensors().len()
        );
    }
    // Rows every `out_steps` steps (the output interval rounded to whole steps of the
    // current Δt); injury samples, and a check of Δt against the stable step of the
    // deformed mesh (`Model::update_time_step`, which may lower it), every `sample_steps`
    // steps and at every row (a chunk ends at the next row); VTU frames every
    // `rows_per_frame` rows and at the end. The run ends at the first step at or after the
    // end time.
    let t_end = case.state.time() + config.end_time;
    let interval = config.output.interval;
    let vtu_interval = config.output.vtu_interval;
    let whole_steps = |dt: f64| {
        let out = ((interval / dt).round() as u64).max(1);
        (
            out,
            ((opts.sample_interval / dt).round() as u64).clamp(1, out),
        )
    };
    let (mut out_steps, mut sample_steps) = whole_steps(dt);
    let rows_per_frame =
        vtu_interval.map(|v| (((v / dt).round() as u64).max(1)).div_ceil(out_steps));
    // A time is reached when the step that lands on it does, up to rounding.
    let reached = |t: f64, target: f64, dt: f64| t + 1e-6 * dt >= target;
    let (mut rows, mut since_row) = (0u64, 0u64);
    let (mut dt_changes, mut dt_now) = (0u32, dt);
    let names: Vec<String> = case.sensors.names().iter().map(|s| s.to_string()).collect();
    let mut h = open_histories(dir, &names)?;
    let mut series = vtu_interval.map(|_| super::series::VtuSeries::new(dir, &config.name));
    let mut scratch = case.model.scratch();
    let nel = case.model.mesh().solid_count();
    let brain_flag: Vec<u8> = {
        let mut f = vec![0u8; nel];
        for &e in case.tracker.selection().elements() {
            f[e as usize] = 1;
        }
        f
    };
    let structure: Vec<u8> = case.solver_structure.clone();
    let imp_v0 = case.state.impactor.map(|s| s.velocity);
    let imp_mass = case.model.config().impactor.as_ref().map(|i| i.mass());
    let dir_imp = case.impact_direction.unwrap_or([0.0, 0.0, 0.0]);
    let progress = (!opts.quiet).then(|| {
        // Position in simulated microseconds.
        let pb = indicatif::ProgressBar::new((config.end_time * 1e6).ceil() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:30} {msg} | wall {elapsed_precise} | ETA {eta_precise}",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        pb
    });
    let (mut t_track, mut max_err) = (0.0f64, 0.0f64);
    let mut peak_force = (0.0f64, 0.0f64);
    let mut peak_acc = (0.0f64, 0.0f64);
    let mut impulse = [0.0f64; 3];
    let mut last_force: Option<(f64, [f64; 3])> = None;
    let mut stopped = None;
    let loop_start = Instant::now();
    // Row at t0 (rest), then one per output interval.
    let write_rows = |case: &mut Case,
                      h: &mut Histories,
                      force: [f64; 3],
                      k: &SkullSample|
     -> Result<f64, ScenarioError> {
        let t = case.state.time();
        let p = case.sensors.pressures(&case.tracker)?;
        h.sensors.push(t, &p)?;
        let s = case.tracker.summary();
        let cur = |f: Field| case.tracker.element_field(f, f64::NAN);
        let fold = |v: Vec<f64>, init: f64, op: fn(f64, f64) -> f64| {
            v.into_iter().filter(|x| x.is_finite()).fold(init, op)
        };
        let sel = case.tracker.selection().elements().to_vec();
        let pick = |v: Vec<f64>| -> Vec<f64> { sel.iter().map(|&e| v[e as usize]).collect() };
        let pressure = pick(cur(Field::Pressure));
        let pmax = fold(pressure.clone(), f64::NEG_INFINITY, f64::max);
        let pmin = fold(pressure, f64::INFINITY, f64::min);
        let vmax = fold(pick(cur(Field::VonMises)), 0.0, f64::max);
        let mps95 = case.tracker.strain_percentile(0.95).unwrap_or(0.0);
        h.injury.push(
            t,
            &[
                s.pressure.percent,
                s.strain.percent,
                s.von_mises.percent,
                s.pressure.millilitres,
                s.strain.millilitres,
                s.von_mises.millilitres,
                s.csdm[0],
                s.csdm[1],
                mps95,
                s.max_strain,
                if pmax.is_finite() { pmax } else { 0.0 },
                if pmin.is_finite() { pmin } else { 0.0 },
                vmax,
            ],
        )?;
        let mom = momentum(case);
        let acc = k.acceleration.unwrap_or([0.0; 3]);
        let a_g = k.acceleration_g().unwrap_or(0.0);
        h.kinematics.push(
            t,
            &[
                k.position[0],
                k.position[1],
                k.position[2],
                k.velocity[0],
                k.velocity[1],
                k.velocity[2],
                acc[0],
                acc[1],
                acc[2],
                a_g,
                mom[0],
                mom[1],
                mom[2],
            ],
        )?;
        let (disp, vel, area) = match &case.state.impactor {
            Some(s) => (
                dot(s.displacement(), dir_imp),
                dot(s.velocity, dir_imp),
                s.contact_area,
            ),
            None => (0.0, 0.0, 0.0),
        };
        h.loads.push(
            t,
            &[force[0], force[1], force[2], norm(force), disp, vel, area],
        )?;
        let e = case.state.energies;
        let err = e.balance_error_percent();
        h.energy.push(
            t,
            &[
                e.kinetic,
                e.internal,
                e.hourglass,
                e.external,
                e.impactor_kinetic,
                e.pad_work,
                err,
                case.state.dt,
                case.model
                    .mass_scaling()
                    .map_or(0.0, |r| 100.0 * r.added_fraction),
            ],
        )?;
        Ok(err)
    };
    let mut last_kin = case.kinematics.sample(&case.model, &case.state)?;
    write_rows(&mut case, &mut h, [0.0; 3], &last_kin)?;
    let mut acc_hist: Vec<(f64, f64)> = Vec::new();
    let write_frame = |case: &Case, series: &mut super::series::VtuSeries| {
        use super::series::CellField;
        let f = |fld: Field| case.tracker.element_field(fld, 0.0);
        let (p, s, v) = (f(Field::Pressure), f(Field::Strain), f(Field::VonMises));
        let (pm, sm) = (f(Field::MaxPressure), f(Field::MaxStrain));
        let inj: Vec<Vec<u8>> = Criterion::ALL
            .iter()
            .map(|&c| f(Field::Injured(c)).iter().map(|&x| x as u8).collect())
            .collect();
        series.write_frame(
            case.state.time(),
            case.model.mesh(),
            &case.state.displacement,
            &case.state.velocity,
            &[
                CellField::U8("structure", &structure),
                CellField::U8("brain", &brain_flag),
                CellField::F64("pressure", &p),
                CellField::F64("max_principal_strain", &s),
                CellField::F64("von_mises", &v),
                CellField::F64("max_pressure", &pm),
                CellField::F64("peak_max_principal_strain", &sm),
                CellField::U8("injured_pressure", &inj[0]),
                CellField::U8("injured_strain", &inj[1]),
                CellField::U8("injured_von_mises", &inj[2]),
            ],
        )
    };
    if let Some(s) = &mut series {
        files.push(write_frame(&case, s)?);
    }
    while !reached(case.state.time(), t_end, dt_now) {
        let left = (((t_end - case.state.time()) / dt_now) - 1e-6)
            .ceil()
            .max(1.0) as u64;
        let n = sample_steps
            .min(out_steps.saturating_sub(since_row).max(1))
            .min(left);
        let (patches, waves) = (&case.patches, &case.waves);
        let res = case.model.run(&mut case.state, &mut scratch, n, |t, f| {
            for p in patches {
                p.apply(t, f);
            }
            for w in waves {
                w.apply(t, f);
            }
        });
        if let Err(e) = res {
            stopped = Some(describe_failure(&case, &e));
            break;
        }
        let tt = Instant::now();
        // Force on the head at the last step: the applied loads plus the contact.
        let mut force = scratch
            .external_mut()
            .iter()
            .fold([0.0; 3], |a, f| add(a, *f));
        if let Some(s) = &case.state.impactor {
            force = add(force, s.force);
        }
        let t = case.state.time();
        if let Some((t0, f0)) = last_force {
            for c in 0..3 {
                impulse[c] += 0.5 * (f0[c] + force[c]) * (t - t0);
            }
        }
        last_force = Some((t, force));
        if norm(force) > peak_force.0 {
            peak_force = (norm(force), t);
        }
        if let Err(e) = case.tracker.update(&case.model, &case.state, &scratch) {
            stopped = Some(format!("injury sampling at {}: {e}", fmt_ms(t)));
            break;
        }
        match case.kinematics.sample(&case.model, &case.state) {
            Ok(k) => {
                if let Some(a) = k.acceleration_g() {
                    acc_hist.push((k.acceleration_time, a));
                    if a * STANDARD_GRAVITY > peak_acc.0 {
                        peak_acc = (a * STANDARD_GRAVITY, k.acceleration_time);
                    }
                }
                last_kin = k;
            }
            Err(e) => {
                stopped = Some(format!("kinematics at {}: {e}", fmt_ms(t)));
                break;
            }
        }
        since_row += n;
        let at_end = reached(t, t_end, dt_now);
        if since_row >= out_steps || at_end {
            rows += 1;
            since_row = 0;
            let err = write_rows(&mut case, &mut h, force, &last_kin)?;
            max_err = max_err.max(err);
            if let (Some(s), Some(k)) = (&mut series, rows_per_frame) {
                if rows % k == 0 || at_end {
                    files.push(write_frame(&case, s)?);
                }
            }
            if let Some(pb) = &progress {
                pb.set_position(((t - (t_end - config.end_time)) * 1e6) as u64);
                pb.set_message(format!(
                    "t = {} / {}  dt = {:.3} µs  E err {:.2} %",
                    fmt_ms(t),
                    fmt_ms(config.end_time),
                    dt_now * 1e6,
                    err
                ));
            }
        }
        // The stable step of the deformed mesh: lower Δt when it fell below it.
        match case.model.update_time_step(&mut case.state) {
            Ok(d) if d != dt_now => {
                dt_changes += 1;
                dt_now = d;
                (out_steps, sample_steps) = whole_steps(d);
            }
            Ok(_) => {}
            Err(e) => {
                stopped = Some(describe_failure(&case, &e));
                break;
            }
        }
        t_track += tt.elapsed().as_secs_f64();
    }
    if let Some(pb) = &progress {
        pb.finish_and_clear();
    }
    let wall_loop = loop_start.elapsed().as_secs_f64();
    if let (Some(m), Some(v0), Some(s)) = (imp_mass, imp_v0, case.state.impactor) {
        // Exact: the impactor's momentum loss is the impulse it delivered.
        impulse = [0, 1, 2].map(|c| m * (v0[c] - s.velocity[c]));
    }
    let momentum = momentum(&case);
    let times = h.sensors.times();
    let sensors = case
        .sensors
        .sensors()
        .iter()
        .map(|l| {
            let (name, pos) = (l.sensor.name.as_str(), l.sensor.position);
            let v = h
                .sensors
                .column(&format!("pressure {name}"))
                .unwrap_or_default();
            let (mut mx, mut mn) = ((f64::NEG_INFINITY, 0.0), (f64::INFINITY, 0.0));
            for (&t, &p) in times.iter().zip(&v) {
                if p > mx.0 {
                    mx = (p, t);
                }
                if p < mn.0 {
                    mn = (p, t);
                }
            }
            SensorPeak {
                name: name.to_string(),
                position: pos,
                max: mx,
                min: mn,
            }
        })
        .collect();
    // HIC from the acceleration at every injury sample (finer than the CSV rows).
    let (kt, acc_g): (Vec<f64>, Vec<f64>) = acc_hist.iter().copied().unzip();
    let hic = (
        hic(&kt, &acc_g, 15e-3).map_or(0.0, |r| r.value),
        hic(&kt, &acc_g, 36e-3).map_or(0.0, |r| r.value),
    );
    for p in [&h.sensors, &h.injury, &h.kinematics, &h.loads, &h.energy] {
        if let Some(p) = p.path() {
            files.push(p.to_path_buf());
        }
    }
    if let Some(s) = &series {
        files.push(s.pvd_path());
    }
    let summary = RunSummary {
        name: config.name.clone(),
        out_dir: dir.clone(),
        mesh: case.mesh_report[0].clone(),
        elements: nel,
        dt,
        dt_end: dt_now,
        dt_changes,
        steps: case.state.step,
        time: case.state.time(),
        end_time: config.end_time,
        stopped,
        mass: case.mass,
        added_mass_percent: case
            .model
            .mass_scaling()
            .map_or(0.0, |r| 100.0 * r.added_fraction),
        added_mass_percent_setup: added_mass_percent,
        wall_time_loop: wall_loop,
        wall_time_total: start.elapsed().as_secs_f64(),
        tracking_share_percent: 100.0 * t_track / wall_loop.max(1e-12),
        element_cycles_per_second: nel as f64 * case.state.step as f64 / wall_loop.max(1e-12),
        threads,
        sensors,
        injury: case.tracker.summary(),
        peak_force,
        impulse,
        momentum,
        peak_acceleration: peak_acc,
        hic,
        max_energy_error_percent: max_err,
        files,
    };
    let mut summary = summary;
    if config.output.plots {
        let figs = super::report::figures(&case, &h, &summary)?;
        summary.files.extend(figs);
    }
    let report = super::report::text_report(&case, &summary);
    let rp = dir.join("report.txt");
    std::fs::write(&rp, &report).map_err(|e| ScenarioError::io(&rp, e))?;
    summary.files.push(rp);
    let sp = dir.join("summary.json");
    summary.files.push(sp.clone());
    let text = serde_json::to_string_pretty(&summary)
        .map_err(|e| ScenarioError::Internal(format!("serialising the summary: {e}")))?;
    std::fs::write(&sp, text).map_err(|e| ScenarioError::io(&sp, e))?;
    Ok(summary)
}

/// The solver's message, with the structure of the element it names: a solid element's
/// index within its kind is turned into the solver's global order (hexahedra, tetrahedra,
/// quadratic tetrahedra) and looked up in [`Case::solver_structure`]; a membrane shell's
/// structure is its own.
fn describe_failure(case: &Case, e: &crate::solver::SolverError) -> String {
    use crate::solver::{ElementKind, SolverError};
    let m = case.model.mesh();
    let key_of = |id: u8| {
        case.table
            .by_id(id)
            .map_or_else(|| format!("id {id}"), |s| s.key.clone())
    };
    let key = match e {
        SolverError::InvertedElement { kind, element, .. }
        | SolverError::NonFiniteElement { kind, element, .. } => match kind {
            ElementKind::Hex8 => case.solver_structure.get(*element).map(|&id| key_of(id)),
            ElementKind::Tet4 => case
                .solver_structure
                .get(m.hex.len() + *element)
                .map(|&id| key_of(id)),
            ElementKind::Tet10 => case
                .solver_structure
                .get(m.hex.len() + m.tet.len() + *element)
                .map(|&id| key_of(id)),
            ElementKind::MembraneTri3 | ElementKind::MembraneQuad4 => {
                let mem = case.model.membranes();
                (*element < mem.shells.len()).then(|| mem.structure_key(*element).to_string())
            }
        },
        _ => None,
    };
    match key {
        Some(key) => format!("{e} (structure {key})"),
        None => e.to_string(),
    }
}

/// The head's linear momentum Σ m v (N·s) in the current state.
fn momentum(case: &Case) -> [f64; 3] {
    case.state
        .velocity
        .iter()
        .zip(case.model.mass())
        .fold([0.0; 3], |a, (v, m)| crate::geom::add(a, v.map(|c| c * m)))
}
