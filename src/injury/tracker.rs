//! Running injury metrics over a selection of elements: maxima, cumulative injured volumes,
//! CSDM, percentile strain, coup and contrecoup pressure.
//!
//! **Sampling.** [`InjuryTracker::update`] is called after [`Model::step`] (or
//! [`Model::run`]). The stress in [`Scratch`] is that of the last force evaluation, at
//! t_n = t_{n+1} − Δt, while the state already holds u^{n+1} and v^{n+1/2}. The tracker
//! therefore evaluates every metric at t_n, with the positions of t_n rebuilt exactly from
//! the leapfrog update, u^n = u^{n+1} − Δt v^{n+1/2}, and the velocity v^{n+1/2} (half a step
//! ahead, for the strain rate only). Before the first step (step 0) it uses u^0, v^0 and the
//! time t0. The maxima are running maxima over the samples taken: sampling every k steps
//! trades cost for resolution (a brain element's wave period is many steps). Cost measured
//! on the 6 mm default head (tests/injury_default_head.rs, 2-core machine): one sample of
//! the 6 600 brain elements (with the sensors and the skull centre of mass) takes about
//! 1.5 ms against 10 ms per solver step, i.e. 13 % of the run when sampling every step and
//! 1.5 % every 10 steps; sample every 2 steps or more to stay under 10 %.
//! [`InjuryTracker::record`] feeds hand-made metrics instead (tests, replay).
//!
//! **Criteria** ([`Thresholds`], defaults from the paper's Table: pressure 173 kPa, Zhang
//! et al. 2004; maximum principal strain 5 %, Margulies et al. 1992; von Mises 11 kPa,
//! Kang et al. 1997). An element is *injured* by a criterion from the first sample at which
//! its metric is strictly above the threshold; pressure counts compression (p > 173 kPa)
//! unless [`PressureCriterion::Magnitude`] (|p| > threshold) is chosen. The **cumulative
//! injured volume** at time t is Σ V0_e over the elements first injured at a time ≤ t (V0 the
//! reference volumes of the solver, m³), also as a percentage of the selection's reference
//! volume and in mL (1 mL = 10⁻⁶ m³).
//!
//! **CSDM_x** (cumulative strain damage measure): the fraction (0–1) of the selection's
//! reference volume whose running peak MPS is above x (x = 0.15, 0.25 by default).
//! **95th-percentile MPS**: the volume-weighted lower percentile of the running peak MPS,
//! the smallest peak value m such that the elements with peak ≤ m hold at least 95 % of the
//! volume ([`InjuryTracker::strain_percentile`]). **Coup / contrecoup**: the largest
//! (most compressive) and the smallest (most tensile) element pressure over the selection
//! and all samples, with the element and the time (the first one reached on ties).
//!
//! **Parallel, deterministic.** Metrics are computed with rayon over fixed chunks, each
//! element writing its own record; reductions (peaks, volume sums) run in element order,
//! so the result does not depend on the thread count. No allocation in `update`.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::metrics::{
    element_metrics, reference_gradients_hex8, reference_gradients_tet4, ElementMetrics,
    StrainMeasure,
};
use super::InjuryError;
use crate::anatomy::inspect::BRAIN_KEYS;
use crate::anatomy::StructureTable;
use crate::solver::{Model, Scratch, SolverState};

/// Elements per parallel work item.
const CHUNK: usize = 512;

/// Per-chunk pressure extremes: (max, slot), (min, slot).
type Extremes = ((f64, usize), (f64, usize));
const NO_EXTREMES: Extremes = ((f64::NEG_INFINITY, usize::MAX), (f64::INFINITY, usize::MAX));

/// One injury criterion.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Pressure above [`Thresholds::pressure`].
    Pressure,
    /// Maximum principal strain above [`Thresholds::strain`].
    Strain,
    /// Von Mises stress above [`Thresholds::von_mises`].
    VonMises,
}

impl Criterion {
    /// All criteria, in the order of [`ElementRecord::injured_at`].
    pub const ALL: [Criterion; 3] = [Criterion::Pressure, Criterion::Strain, Criterion::VonMises];

    /// Short name (`pressure`, `strain`, `von_mises`).
    pub fn name(self) -> &'static str {
        match self {
            Criterion::Pressure => "pressure",
            Criterion::Strain => "strain",
            Criterion::VonMises => "von_mises",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// Injury thresholds (SI). Build with [`Thresholds::new`] or check with
/// [`Thresholds::validate`]: each must be finite and > 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Pressure threshold (Pa); default 173 kPa.
    pub pressure: f64,
    /// Maximum principal strain threshold (dimensionless); default 0.05.
    pub strain: f64,
    /// Von Mises stress threshold (Pa); default 11 kPa.
    pub von_mises: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds {
            pressure: 173e3,
            strain: 0.05,
            von_mises: 11e3,
        }
    }
}

impl Thresholds {
    /// Checked thresholds: pressure (Pa), strain (dimensionless), von Mises (Pa).
    pub fn new(pressure: f64, strain: f64, von_mises: f64) -> Result<Self, InjuryError> {
        let t = Thresholds {
            pressure,
            strain,
            von_mises,
        };
        t.validate()?;
        Ok(t)
    }

    /// Error naming the first threshold that is ≤ 0 or not finite.
    pub fn validate(&self) -> Result<(), InjuryError> {
        for (name, value) in [
            ("pressure", self.pressure),
            ("strain", self.strain),
            ("von_mises", self.von_mises),
        ] {
            if !(value.is_finite() && value > 0.0) {
                return Err(InjuryError::InvalidThreshold { name, value });
            }
        }
        Ok(())
    }

    /// The threshold of criterion `c` (Pa or dimensionless).
    pub fn of(&self, c: Criterion) -> f64 {
        match c {
            Criterion::Pressure => self.pressure,
            Criterion::Strain => self.strain,
            Criterion::VonMises => self.von_mises,
        }
    }
}

/// Which pressures count for the pressure criterion.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PressureCriterion {
    /// Compression only: p > threshold (the default; the paper's focal criterion).
    #[default]
    Compression,
    /// Either sign: |p| > threshold.
    Magnitude,
}

/// Options of an [`InjuryTracker`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrackerOptions {
    /// Injury thresholds.
    pub thresholds: Thresholds,
    /// Strain tensor of the MPS.
    pub strain_measure: StrainMeasure,
    /// Sign convention of the pressure criterion.
    pub pressure_criterion: PressureCriterion,
    /// The two CSDM strain levels of [`InjurySummary`] (dimensionless); default 0.15, 0.25.
    pub csdm_levels: [f64; 2],
}

impl Default for TrackerOptions {
    fn default() -> Self {
        TrackerOptions {
            thresholds: Thresholds::default(),
            strain_measure: StrainMeasure::GreenLagrange,
            pressure_criterion: PressureCriterion::Compression,
            csdm_levels: [0.15, 0.25],
        }
    }
}

impl TrackerOptions {
    /// Checks the thresholds and the CSDM levels (finite, > 0).
    pub fn validate(&self) -> Result<(), InjuryError> {
        self.thresholds.validate()?;
        for (i, &l) in self.csdm_levels.iter().enumerate() {
            if !(l.is_finite() && l > 0.0) {
                return Err(InjuryError::InvalidParameter {
                    name: format!("csdm_levels[{i}]"),
                    value: l,
                    reason: "a CSDM strain level must be finite and > 0".into(),
                });
            }
        }
        Ok(())
    }
}

/// The elements an [`InjuryTracker`] watches: global solid indices (ascending, unique) and
/// the structure keys they came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    keys: Vec<String>,
    elements: Vec<u32>,
}

impl Selection {
    /// The default brain structures: cerebrum and cerebellum grey and white matter, medulla,
    /// midbrain and pons ([`BRAIN_KEYS`]).
    pub const BRAIN: [&'static str; 7] = BRAIN_KEYS;

    /// The elements whose structure id (`structure[e]`, one per solid element in the
    /// solver's order, e.g. [`crate::mesh::Mesh::structure`]) is one of the structures
    /// `keys` of `table`. Errors: a key not in the table, or no element selected.
    pub fn by_structure<S: AsRef<str>>(
        structure: &[u8],
        table: &StructureTable,
        keys: &[S],
    ) -> Result<Self, InjuryError> {
        let mut wanted = [false; 256];
        let mut names = Vec::with_capacity(keys.len());
        for k in keys {
            let k = k.as_ref();
            let s = table
                .by_key(k)
                .ok_or_else(|| InjuryError::UnknownStructure { key: k.to_string() })?;
            wanted[s.id as usize] = true;
            names.push(k.to_string());
        }
        let elements: Vec<u32> = structure
            .iter()
            .enumerate()
            .filter(|(_, &id)| wanted[id as usize])
            .map(|(e, _)| e as u32)
            .collect();
        if elements.is_empty() {
            return Err(InjuryError::EmptySelection(format!(
                "no element of the structures {} in the mesh",
                names.join(", ")
            )));
        }
        Ok(Selection {
            keys: names,
            elements,
        })
    }

    /// The brain ([`Self::BRAIN`]).
    pub fn brain(structure: &[u8], table: &StructureTable) -> Result<Self, InjuryError> {
        Self::by_structure(structure, table, &Self::BRAIN)
    }

    /// Explicit global element indices (sorted and deduplicated here); `label` is kept as
    /// the only key. Error if empty.
    pub fn from_elements(label: &str, mut elements: Vec<u32>) -> Result<Self, InjuryError> {
        elements.sort_unstable();
        elements.dedup();
        if elements.is_empty() {
            return Err(InjuryError::EmptySelection(format!(
                "no element given for \"{label}\""
            )));
        }
        Ok(Selection {
            keys: vec![label.to_string()],
            elements,
        })
    }

    /// Global solid element indices, ascending.
    pub fn elements(&self) -> &[u32] {
        &self.elements
    }
    /// The structure keys (or the label) of the selection.
    pub fn keys(&self) -> &[String] {
        &self.keys
    }
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.elements.len()
    }
    /// Whether empty (never, for a constructed selection).
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }
}

/// An extreme value with where and when it happened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PeakEvent {
    /// The value (SI).
    pub value: f64,
    /// Global solid element index.
    pub element: u32,
    /// Sample time (s).
    pub time: f64,
}

/// Everything the tracker keeps for one element of the selection.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ElementRecord {
    /// Metrics of the last sample.
    pub current: ElementMetrics,
    /// Running maximum pressure (Pa).
    pub max_pressure: f64,
    /// Running minimum pressure (Pa; negative in tension).
    pub min_pressure: f64,
    /// Running maximum von Mises stress (Pa).
    pub max_von_mises: f64,
    /// Running maximum principal strain (dimensionless).
    pub max_strain: f64,
    /// Running maximum principal strain rate (1/s).
    pub max_strain_rate: f64,
    /// Per criterion ([`Criterion::ALL`] order): the first sample time (s) at which the
    /// threshold was exceeded, `None` if never.
    pub injured_at: [Option<f64>; 3],
}

/// The serde state of an [`InjuryTracker`] (what an FMU snapshot must keep).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct InjuryState {
    /// Number of samples taken.
    pub samples: u64,
    /// Time of the last sample (s); meaningless while `samples` is 0.
    pub time: f64,
    /// One record per element of the selection, in selection order.
    pub elements: Vec<ElementRecord>,
    /// Largest pressure over the selection and all samples (coup).
    pub coup: Option<PeakEvent>,
    /// Smallest pressure over the selection and all samples (contrecoup).
    pub contrecoup: Option<PeakEvent>,
}

/// A volume (m³) with its share of the selection (%) and in mL.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct InjuredVolume {
    /// Volume (m³).
    pub volume: f64,
    /// Percentage of the selection's reference volume.
    pub percent: f64,
    /// Volume in millilitres (10⁻⁶ m³).
    pub millilitres: f64,
}

/// Summary of the tracker at its last sample (module doc for the definitions).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjurySummary {
    /// Time of the last sample (s).
    pub time: f64,
    /// Samples taken.
    pub samples: u64,
    /// Reference volume of the selection (m³).
    pub selection_volume: f64,
    /// Cumulative volume injured by pressure.
    pub pressure: InjuredVolume,
    /// Cumulative volume injured by maximum principal strain.
    pub strain: InjuredVolume,
    /// Cumulative volume injured by von Mises stress.
    pub von_mises: InjuredVolume,
    /// The CSDM strain levels ([`TrackerOptions::csdm_levels`]).
    pub csdm_levels: [f64; 2],
    /// CSDM at those levels (fractions 0–1 of the selection volume).
    pub csdm: [f64; 2],
    /// 95th-percentile (volume-weighted) running peak MPS.
    pub mps95: f64,
    /// Largest running peak MPS (dimensionless).
    pub max_strain: f64,
    /// Largest running peak strain rate (1/s).
    pub max_strain_rate: f64,
    /// Largest running peak von Mises stress (Pa).
    pub max_von_mises: f64,
    /// Peak coup (largest) pressure.
    pub coup: Option<PeakEvent>,
    /// Peak contrecoup (smallest) pressure.
    pub contrecoup: Option<PeakEvent>,
}

/// Injury metrics over a [`Selection`] of a solver [`Model`] (module doc).
#[derive(Debug, Clone)]
pub struct InjuryTracker {
    options: TrackerOptions,
    selection: Selection,
    n_hex: usize,
    n_tet: usize,
    n_tet10: usize,
    n_nodes: usize,
    /// Selected hexahedra, tetrahedra and quadratic tetrahedra (model indices of each kind).
    hex: Vec<u32>,
    tet: Vec<u32>,
    tet10: Vec<u32>,
    hex_b0: Vec<[[f64; 3]; 8]>,
    tet_b0: Vec<[[f64; 3]; 4]>,
    /// Volume average of the reference gradients over the 4 Gauss points of each selected
    /// tet10 (`Σ_g w_g ∇N_I(ξ_g) / V0`, 1/m; with the composite formulation over its 8
    /// sub-tetrahedra, `Σ_k V0_k B0_kI / V0`), so `F = I + Σ_I u_I ⊗ b_I` is the element's
    /// mean deformation gradient.
    tet10_b0: Vec<[[f64; 3]; 10]>,
    volume: Vec<f64>,
    total_volume: f64,
    buffer: Vec<ElementMetrics>,
    extremes: Vec<Extremes>,
    state: InjuryState,
}

impl InjuryTracker {
    /// A tracker for `selection` of `model`'s elements with `options` (validated). Errors:
    /// a selected index beyond the model's elements, a bad threshold or CSDM level.
    pub fn new(
        model: &Model,
        selection: Selection,
        options: TrackerOptions,
    ) -> Result<Self, InjuryError> {
        options.validate()?;
        let mesh = model.mesh();
        let (n_hex, n_tet, n_tet10) = (mesh.hex.len(), mesh.tet.len(), mesh.tet10.len());
        if let Some(&last) = selection.elements.last() {
            if last as usize >= n_hex + n_tet + n_tet10 {
                return Err(InjuryError::Mismatch {
                    what: format!("injury selection element {last}"),
                    reason: format!(
                        "out of range: the model has {} solid elements",
                        n_hex + n_tet + n_tet10
                    ),
                });
            }
        }
        // Global order: hexahedra, then tetrahedra, then quadratic tetrahedra.
        let split = selection
            .elements
            .partition_point(|&e| (e as usize) < n_hex);
        let split10 = selection
            .elements
            .partition_point(|&e| (e as usize) < n_hex + n_tet);
        let hex: Vec<u32> = selection.elements[..split].to_vec();
        let tet: Vec<u32> = selection.elements[split..split10]
            .iter()
            .map(|&e| e - n_hex as u32)
            .collect();
        let tet10: Vec<u32> = selection.elements[split10..]
            .iter()
            .map(|&e| e - (n_hex + n_tet) as u32)
            .collect();
        let mut hex_b0 = Vec::with_capacity(hex.len());
        let mut tet_b0 = Vec::with_capacity(tet.len());
        let mut volume = Vec::with_capacity(selection.len());
        for &e in &hex {
            let x0 = mesh.hex[e as usize].map(|n| mesh.nodes[n as usize]);
            let (b0, _) = reference_gradients_hex8(&x0).ok_or_else(|| InjuryError::Mismatch {
                what: format!("element {e}"),
                reason: "reference volume ≤ 0".into(),
            })?;
            hex_b0.push(b0);
            volume.push(model.hex_reference_volume()[e as usize]);
        }
        for &t in &tet {
            let x0 = mesh.tet[t as usize].map(|n| mesh.nodes[n as usize]);
            let (b0, _) = reference_gradients_tet4(&x0).ok_or_else(|| InjuryError::Mismatch {
                what: format!("element {}", t as usize + n_hex),
                reason: "reference volume ≤ 0".into(),
            })?;
            tet_b0.push(b0);
            volume.push(model.tet_reference_volume()[t as usize]);
        }
        let mut tet10_b0 = Vec::with_capacity(tet10.len());
        let composite = model.config().tet10.is_composite();
        for &q in &tet10 {
            let x0: [[f64; 3]; 10] = mesh.tet10[q as usize].map(|n| mesh.nodes[n as usize]);
            if composite {
                // The composite element's own kinematics: the volume average over its
                // linear sub-tetrahedra.
                let c = crate::solver::tet10_composite::Reference::new(&x0).map_err(|_| {
                    InjuryError::Mismatch {
                        what: format!("element {}", q as usize + n_hex + n_tet),
                        reason: "a composite sub-tetrahedron has a volume ≤ 0".into(),
                    }
                })?;
                tet10_b0.push(c.mean_gradients());
                volume.push(model.tet10_reference_volume()[q as usize]);
                continue;
            }
            let r =
                crate::solver::tet10::Reference::new(&x0).map_err(|_| InjuryError::Mismatch {
                    what: format!("element {}", q as usize + n_hex + n_tet),
                    reason: "reference Jacobian ≤ 0 at a Gauss point".into(),
                })?;
            let v0: f64 = r.w0.iter().sum();
            let mut b = [[0.0; 3]; 10];
            for (g, w) in r.w0.iter().enumerate() {
                for (bi, gi) in b.iter_mut().zip(&r.b0[g]) {
                    for (bk, gk) in bi.iter_mut().zip(gi) {
                        *bk += w * gk / v0;
                    }
                }
            }
            tet10_b0.push(b);
            volume.push(model.tet10_reference_volume()[q as usize]);
        }
        let n = selection.len();
        let total_volume = volume.iter().sum();
        Ok(InjuryTracker {
            options,
            n_hex,
            n_tet,
            n_tet10,
            n_nodes: mesh.nodes.len(),
            hex,
            tet,
            tet10,
            hex_b0,
            tet_b0,
            tet10_b0,
            volume,
            total_volume,
            buffer: vec![ElementMetrics::default(); n],
            extremes: vec![NO_EXTREMES; n.div_ceil(CHUNK)],
            state: InjuryState {
                elements: vec![ElementRecord::default(); n],
                ..InjuryState::default()
            },
            selection,
        })
    }

    /// A tracker without a model, for hand-made histories fed by [`Self::record`]: one
    /// element per entry of `volumes` (m³, each finite and > 0), global indices 0, 1, …
    pub fn from_volumes(volumes: Vec<f64>, options: TrackerOptions) -> Result<Self, InjuryError> {
        options.validate()?;
        for (i, &v) in volumes.iter().enumerate() {
            if !(v.is_finite() && v > 0.0) {
                return Err(InjuryError::InvalidParameter {
                    name: format!("volumes[{i}]"),
                    value: v,
                    reason: "an element volume must be finite and > 0 (m³)".into(),
                });
            }
        }
        let n = volumes.len();
        let selection = Selection::from_elements("elements", (0..n as u32).collect())?;
        Ok(InjuryTracker {
            options,
            n_hex: 0,
            n_tet: 0,
            n_tet10: 0,
            n_nodes: 0,
            hex: Vec::new(),
            tet: Vec::new(),
            hex_b0: Vec::new(),
            tet_b0: Vec::new(),
            tet10: Vec::new(),
            tet10_b0: Vec::new(),
            total_volume: volumes.iter().sum(),
            volume: volumes,
            buffer: vec![ElementMetrics::default(); n],
            extremes: vec![NO_EXTREMES; n.div_ceil(CHUNK)],
            state: InjuryState {
                elements: vec![ElementRecord::default(); n],
                ..InjuryState::default()
            },
            selection,
        })
    }

    /// Samples the metrics of every selected element from the solver after a step (module
    /// doc: evaluated at t_n = `state.time()` − Δt) and updates the running values. Errors:
    /// arrays of another model, a time before the previous sample, an inverted selected
    /// element, a non-finite metric (nothing is updated then).
    pub fn update(
        &mut self,
        model: &Model,
        state: &SolverState,
        scratch: &Scratch,
    ) -> Result<(), InjuryError> {
        let mesh = model.mesh();
        if mesh.hex.len() != self.n_hex
            || mesh.tet.len() != self.n_tet
            || mesh.tet10.len() != self.n_tet10
            || mesh.nodes.len() != self.n_nodes
            || state.displacement.len() != self.n_nodes
            || state.velocity.len() != self.n_nodes
        {
            return Err(InjuryError::Mismatch {
                what: "InjuryTracker::update".into(),
                reason: format!(
                    "the tracker was built for {} nodes, {} hexahedra, {} tetrahedra and {} \
                     quadratic tetrahedra; got a model with {}, {}, {}, {} and a state with {} \
                     nodes",
                    self.n_nodes,
                    self.n_hex,
                    self.n_tet,
                    self.n_tet10,
                    mesh.nodes.len(),
                    mesh.hex.len(),
                    mesh.tet.len(),
                    mesh.tet10.len(),
                    state.displacement.len()
                ),
            });
        }
        // The time of the last force evaluation, t_{n−1} = t_n − Δt_{n−1}, as the solver
        // counts time.
        let back = state.last_step();
        let time = state.time() - back;
        let u = &state.displacement[..];
        let v = &state.velocity[..];
        let measure = self.options.strain_measure;
        let nh = self.hex.len();
        let (hb, rest) = self.buffer.split_at_mut(nh);
        let (tb, qb) = rest.split_at_mut(self.tet.len());
        let gather = |n: u32| {
            let (ui, vi) = (u[n as usize], v[n as usize]);
            (
                [
                    ui[0] - back * vi[0],
                    ui[1] - back * vi[1],
                    ui[2] - back * vi[2],
                ],
                vi,
            )
        };
        let (hex, hex_b0) = (&self.hex, &self.hex_b0);
        hb.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (k, m) in out.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let e = hex[i] as usize;
                let conn = &mesh.hex[e];
                let mut ue = [[0.0; 3]; 8];
                let mut ve = [[0.0; 3]; 8];
                for j in 0..8 {
                    (ue[j], ve[j]) = gather(conn[j]);
                }
                *m = element_metrics(&scratch.hex_stress(e), &ue, &ve, &hex_b0[i], measure);
            }
        });
        let (tet, tet_b0) = (&self.tet, &self.tet_b0);
        tb.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (k, m) in out.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let e = tet[i] as usize;
                let conn = &mesh.tet[e];
                let mut ue = [[0.0; 3]; 4];
                let mut ve = [[0.0; 3]; 4];
                for j in 0..4 {
                    (ue[j], ve[j]) = gather(conn[j]);
                }
                *m = element_metrics(&scratch.tet_stress(e), &ue, &ve, &tet_b0[i], measure);
            }
        });
        let (tet10, tet10_b0) = (&self.tet10, &self.tet10_b0);
        qb.par_chunks_mut(CHUNK).enumerate().for_each(|(c, out)| {
            for (k, m) in out.iter_mut().enumerate() {
                let i = c * CHUNK + k;
                let e = tet10[i] as usize;
                let conn = &mesh.tet10[e];
                let mut ue = [[0.0; 3]; 10];
                let mut ve = [[0.0; 3]; 10];
                for j in 0..10 {
                    (ue[j], ve[j]) = gather(conn[j]);
                }
                *m = element_metrics(&scratch.tet10_stress(e), &ue, &ve, &tet10_b0[i], measure);
            }
        });
        let buffer = std::mem::take(&mut self.buffer);
        let r = self.apply(time, &buffer);
        self.buffer = buffer;
        r
    }

    /// Records hand-made metrics `metrics` (one per selected element, selection order) as a
    /// sample at `time` (s). Same checks and updates as [`Self::update`]; only the pressure,
    /// von Mises stress, strain, strain rate and Jacobian of each entry are used.
    pub fn record(&mut self, time: f64, metrics: &[ElementMetrics]) -> Result<(), InjuryError> {
        if metrics.len() != self.selection.len() {
            return Err(InjuryError::Mismatch {
                what: "InjuryTracker::record".into(),
                reason: format!(
                    "{} metrics for a selection of {} elements",
                    metrics.len(),
                    self.selection.len()
                ),
            });
        }
        self.apply(time, metrics)
    }

    fn apply(&mut self, time: f64, metrics: &[ElementMetrics]) -> Result<(), InjuryError> {
        if !time.is_finite() {
            return Err(InjuryError::InvalidParameter {
                name: "sample time".into(),
                value: time,
                reason: "must be finite (s)".into(),
            });
        }
        if self.state.samples > 0 && time < self.state.time {
            return Err(InjuryError::TimeNotIncreasing {
                time,
                previous: self.state.time,
            });
        }
        // Validate everything first, so that an error leaves the state untouched.
        for (i, m) in metrics.iter().enumerate() {
            let element = self.selection.elements[i] as usize;
            if m.jacobian.is_nan() || m.jacobian <= 0.0 {
                return Err(InjuryError::InvertedElement {
                    element,
                    jacobian: m.jacobian,
                    time,
                });
            }
            for (quantity, x) in [
                ("pressure", m.pressure),
                ("von Mises stress", m.von_mises),
                ("maximum principal strain", m.strain),
                ("maximum principal strain rate", m.strain_rate),
            ] {
                if !x.is_finite() {
                    return Err(InjuryError::NonFinite {
                        element,
                        quantity,
                        time,
                    });
                }
            }
        }
        let first = self.state.samples == 0;
        let th = self.options.thresholds;
        let magnitude = self.options.pressure_criterion == PressureCriterion::Magnitude;
        let elements = &self.selection.elements;
        // Per chunk: (max pressure, its slot), (min pressure, its slot); first on ties.
        let mut extremes = std::mem::take(&mut self.extremes);
        extremes.resize(metrics.len().div_ceil(CHUNK), NO_EXTREMES);
        self.state
            .elements
            .par_chunks_mut(CHUNK)
            .zip(metrics.par_chunks(CHUNK))
            .zip(extremes.par_iter_mut())
            .enumerate()
            .for_each(|(c, ((recs, ms), out))| {
                let mut hi = (f64::NEG_INFINITY, usize::MAX);
                let mut lo = (f64::INFINITY, usize::MAX);
                for (k, (r, m)) in recs.iter_mut().zip(ms).enumerate() {
                    let i = c * CHUNK + k;
                    r.current = *m;
                    if first {
                        r.max_pressure = m.pressure;
                        r.min_pressure = m.pressure;
                        r.max_von_mises = m.von_mises;
                        r.max_strain = m.strain;
                        r.max_strain_rate = m.strain_rate;
                    } else {
                        r.max_pressure = r.max_pressure.max(m.pressure);
                        r.min_pressure = r.min_pressure.min(m.pressure);
                        r.max_von_mises = r.max_von_mises.max(m.von_mises);
                        r.max_strain = r.max_strain.max(m.strain);
                        r.max_strain_rate = r.max_strain_rate.max(m.strain_rate);
                    }
                    let p = if magnitude {
                        m.pressure.abs()
                    } else {
                        m.pressure
                    };
                    let over = [
                        p > th.pressure,
                        m.strain > th.strain,
                        m.von_mises > th.von_mises,
                    ];
                    for (at, o) in r.injured_at.iter_mut().zip(over) {
                        if o && at.is_none() {
                            *at = Some(time);
                        }
                    }
                    if m.pressure > hi.0 {
                        hi = (m.pressure, i);
                    }
                    if m.pressure < lo.0 {
                        lo = (m.pressure, i);
                    }
                }
                *out = (hi, lo);
            });
        let mut hi = (f64::NEG_INFINITY, usize::MAX);
        let mut lo = (f64::INFINITY, usize::MAX);
        for &(h, l) in &extremes {
            if h.0 > hi.0 {
                hi = h;
            }
            if l.0 < lo.0 {
                lo = l;
            }
        }
        self.extremes = extremes;
        if hi.1 != usize::MAX && self.state.coup.is_none_or(|c| hi.0 > c.value) {
            self.state.coup = Some(PeakEvent {
                value: hi.0,
                element: elements[hi.1],
                time,
            });
        }
        if lo.1 != usize::MAX && self.state.contrecoup.is_none_or(|c| lo.0 < c.value) {
            self.state.contrecoup = Some(PeakEvent {
                value: lo.0,
                element: elements[lo.1],
                time,
            });
        }
        self.state.samples += 1;
        self.state.time = time;
        Ok(())
    }

    /// The serde state (running values), for snapshots.
    pub fn state(&self) -> &InjuryState {
        &self.state
    }

    /// Restores a state from [`Self::state`] of a tracker over the same selection. Error if
    /// its element count differs or a recorded time is not finite.
    pub fn restore(&mut self, state: InjuryState) -> Result<(), InjuryError> {
        if state.elements.len() != self.selection.len() {
            return Err(InjuryError::Mismatch {
                what: "injury state".into(),
                reason: format!(
                    "has {} element records for a selection of {} elements",
                    state.elements.len(),
                    self.selection.len()
                ),
            });
        }
        if state.samples > 0 && !state.time.is_finite() {
            return Err(InjuryError::Mismatch {
                what: "injury state".into(),
                reason: format!("time {} is not finite", state.time),
            });
        }
        self.state = state;
        Ok(())
    }

    /// Starts over: no samples, no maxima, nothing injured.
    pub fn reset(&mut self) {
        self.state = InjuryState {
            elements: vec![ElementRecord::default(); self.selection.len()],
            ..InjuryState::default()
        };
    }

    /// The options.
    pub fn options(&self) -> &TrackerOptions {
        &self.options
    }
    /// The selection.
    pub fn selection(&self) -> &Selection {
        &self.selection
    }
    /// Reference volume V0 of each selected element (m³), selection order.
    pub fn volumes(&self) -> &[f64] {
        &self.volume
    }
    /// Reference volume of the selection Σ V0 (m³).
    pub fn selection_volume(&self) -> f64 {
        self.total_volume
    }
    /// Metrics of the last sample, selection order.
    pub fn current(&self) -> impl ExactSizeIterator<Item = &ElementMetrics> + '_ {
        self.state.elements.iter().map(|r| &r.current)
    }

    fn volume_share(&self, volume: f64) -> InjuredVolume {
        InjuredVolume {
            volume,
            percent: 100.0 * volume / self.total_volume,
            millilitres: volume * 1e6,
        }
    }

    /// Cumulative volume injured by criterion `c` at time `t` (s): Σ V0 of the elements
    /// first injured at a sample time ≤ t (module doc). Times after the last sample give the
    /// value at the last sample.
    pub fn injured_volume(&self, c: Criterion, t: f64) -> InjuredVolume {
        let k = c.index();
        let v = self
            .state
            .elements
            .iter()
            .zip(&self.volume)
            .filter(|(r, _)| r.injured_at[k].is_some_and(|at| at <= t))
            .map(|(_, v)| v)
            .sum();
        self.volume_share(v)
    }

    /// Cumulative volume injured by criterion `c` up to the last sample.
    pub fn injured_volume_now(&self, c: Criterion) -> InjuredVolume {
        self.injured_volume(c, f64::INFINITY)
    }

    /// CSDM at strain level `level`: the fraction (0–1) of the selection volume whose running
    /// peak MPS is above `level`.
    pub fn csdm(&self, level: f64) -> f64 {
        let v: f64 = self
            .state
            .elements
            .iter()
            .zip(&self.volume)
            .filter(|(r, _)| r.max_strain > level)
            .map(|(_, v)| v)
            .sum();
        v / self.total_volume
    }

    /// Volume-weighted lower percentile of the running peak MPS: the smallest peak value m
    /// with Σ_{peak ≤ m} V0 ≥ q Σ V0, for q in (0, 1] (q = 0.95: the 95th percentile). Error
    /// if q is outside (0, 1]. O(n log n).
    pub fn strain_percentile(&self, q: f64) -> Result<f64, InjuryError> {
        if !(q > 0.0 && q <= 1.0) {
            return Err(InjuryError::InvalidParameter {
                name: "percentile".into(),
                value: q,
                reason: "must be in (0, 1]".into(),
            });
        }
        let mut order: Vec<(f64, f64)> = self
            .state
            .elements
            .iter()
            .zip(&self.volume)
            .map(|(r, &v)| (r.max_strain, v))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let target = q * self.total_volume * (1.0 - 1e-12);
        let mut acc = 0.0;
        for &(s, v) in &order {
            acc += v;
            if acc >= target {
                return Ok(s);
            }
        }
        Ok(order.last().map_or(0.0, |x| x.0))
    }

    /// Summary at the last sample (module doc for the definitions).
    pub fn summary(&self) -> InjurySummary {
        let fold = |f: fn(&ElementRecord) -> f64| {
            self.state
                .elements
                .iter()
                .map(f)
                .fold(f64::NEG_INFINITY, f64::max)
        };
        let levels = self.options.csdm_levels;
        InjurySummary {
            time: self.state.time,
            samples: self.state.samples,
            selection_volume: self.total_volume,
            pressure: self.injured_volume_now(Criterion::Pressure),
            strain: self.injured_volume_now(Criterion::Strain),
            von_mises: self.injured_volume_now(Criterion::VonMises),
            csdm_levels: levels,
            csdm: [self.csdm(levels[0]), self.csdm(levels[1])],
            mps95: self.strain_percentile(0.95).unwrap_or(0.0),
            max_strain: fold(|r| r.max_strain),
            max_strain_rate: fold(|r| r.max_strain_rate),
            max_von_mises: fold(|r| r.max_von_mises),
            coup: self.state.coup,
            contrecoup: self.state.contrecoup,
        }
    }

    /// Number of solid elements of the model (hexahedra + tetrahedra + quadratic
    /// tetrahedra); the length of the arrays of [`Self::element_field`].
    pub fn model_elements(&self) -> usize {
        if self.n_hex + self.n_tet + self.n_tet10 == 0 {
            self.selection.len()
        } else {
            self.n_hex + self.n_tet + self.n_tet10
        }
    }

    /// A per-element array over ALL the model's solid elements (global order, for the VTU
    /// writer): `field` of each selected element, `fill` elsewhere.
    pub fn element_field(&self, field: Field, fill: f64) -> Vec<f64> {
        let mut out = vec![fill; self.model_elements()];
        for (r, &e) in self.state.elements.iter().zip(&self.selection.elements) {
            out[e as usize] = field.of(r);
        }
        out
    }
}

/// A per-element quantity of an [`ElementRecord`], for [`InjuryTracker::element_field`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Field {
    /// Current pressure (Pa).
    Pressure,
    /// Current von Mises stress (Pa).
    VonMises,
    /// Current maximum principal strain.
    Strain,
    /// Current maximum principal strain rate (1/s).
    StrainRate,
    /// Running maximum pressure (Pa).
    MaxPressure,
    /// Running minimum pressure (Pa).
    MinPressure,
    /// Running maximum von Mises stress (Pa).
    MaxVonMises,
    /// Running maximum principal strain.
    MaxStrain,
    /// Running maximum strain rate (1/s).
    MaxStrainRate,
    /// 1 if injured by the criterion up to the last sample, else 0.
    Injured(Criterion),
}

impl Field {
    /// The value of this field in record `r`.
    pub fn of(self, r: &ElementRecord) -> f64 {
        match self {
            Field::Pressure => r.current.pressure,
            Field::VonMises => r.current.von_mises,
            Field::Strain => r.current.strain,
            Field::StrainRate => r.current.strain_rate,
            Field::MaxPressure => r.max_pressure,
            Field::MinPressure => r.min_pressure,
            Field::MaxVonMises => r.max_von_mises,
            Field::MaxStrain => r.max_strain,
            Field::MaxStrainRate => r.max_strain_rate,
            Field::Injured(c) => {
                if r.injured_at[c.index()].is_some() {
                    1.0
                } else {
                    0.0
                }
            }
        }
    }

    /// A name for file headers (`pressure`, `max_strain`, `injured_pressure`, …).
    pub fn name(self) -> String {
        match self {
            Field::Pressure => "pressure".into(),
            Field::VonMises => "von_mises".into(),
            Field::Strain => "strain".into(),
            Field::StrainRate => "strain_rate".into(),
            Field::MaxPressure => "max_pressure".into(),
            Field::MinPressure => "min_pressure".into(),
            Field::MaxVonMises => "max_von_mises".into(),
            Field::MaxStrain => "max_strain".into(),
            Field::MaxStrainRate => "max_strain_rate".into(),
            Field::Injured(c) => format!("injured_{}", c.name()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(pressure: f64, von_mises: f64, strain: f64, strain_rate: f64) -> ElementMetrics {
        ElementMetrics {
            pressure,
            von_mises,
            strain,
            strain_rate,
            jacobian: 1.0,
        }
    }

    /// Four elements of 1, 2, 3, 4 mL and a three-sample hand-made history.
    fn history() -> InjuryTracker {
        let mut t =
            InjuryTracker::from_volumes(vec![1e-6, 2e-6, 3e-6, 4e-6], TrackerOptions::default())
                .unwrap();
        // t = 0: nothing above any threshold.
        t.record(
            0.0,
            &[
                m(0.0, 0.0, 0.0, 0.0),
                m(1e3, 1e3, 0.01, 1.0),
                m(-1e3, 2e3, 0.02, 2.0),
                m(0.0, 0.0, 0.0, 0.0),
            ],
        )
        .unwrap();
        // t = 1 ms: element 0 above the pressure (180 kPa), element 2 above the strain (6 %),
        // element 3 strongly negative (−200 kPa: no compression injury) and above von Mises.
        t.record(
            1e-3,
            &[
                m(180e3, 5e3, 0.03, 10.0),
                m(100e3, 10e3, 0.04, 20.0),
                m(-50e3, 4e3, 0.06, 30.0),
                m(-200e3, 12e3, 0.16, 5.0),
            ],
        )
        .unwrap();
        // t = 2 ms: everything back down except element 1, which now passes 173 kPa and
        // 5 % strain; element 0's pressure falls (its injury stays).
        t.record(
            2e-3,
            &[
                m(10e3, 1e3, 0.01, 0.0),
                m(174e3, 10.9e3, 0.26, 1.0),
                m(0.0, 0.0, 0.0, -3.0),
                m(0.0, 0.0, 0.0, 0.0),
            ],
        )
        .unwrap();
        t
    }

    #[test]
    fn thresholds_are_checked() {
        assert!(Thresholds::new(173e3, 0.05, 11e3).is_ok());
        for (p, s, v, name) in [
            (0.0, 0.05, 11e3, "pressure"),
            (173e3, -0.05, 11e3, "strain"),
            (173e3, 0.05, f64::NAN, "von_mises"),
            (f64::INFINITY, 0.05, 11e3, "pressure"),
        ] {
            let e = Thresholds::new(p, s, v).unwrap_err();
            assert!(matches!(e, InjuryError::InvalidThreshold { name: n, .. } if n == name));
            assert!(e.to_string().contains(name), "{e}");
        }
        let mut o = TrackerOptions::default();
        o.csdm_levels[1] = 0.0;
        assert!(InjuryTracker::from_volumes(vec![1.0], o).is_err());
    }

    #[test]
    fn cumulative_injured_volumes_by_hand() {
        let t = history();
        let total = 10e-6;
        assert!((t.selection_volume() - total).abs() < 1e-20);
        // Pressure: element 0 from 1 ms (1 mL), element 1 from 2 ms (2 mL).
        let p = |time| t.injured_volume(Criterion::Pressure, time);
        assert_eq!(p(0.5e-3).volume, 0.0);
        assert_eq!(p(1e-3).volume, 1e-6);
        assert!((p(1.5e-3).millilitres - 1.0).abs() < 1e-12);
        assert!((p(2e-3).volume - 3e-6).abs() < 1e-21);
        assert!((p(2e-3).percent - 30.0).abs() < 1e-12);
        // Strain: element 2 (1 ms), 3 (1 ms), 1 (2 ms) → 7 mL then 9 mL.
        let s = |time| t.injured_volume(Criterion::Strain, time).millilitres;
        assert!((s(1e-3) - 7.0).abs() < 1e-12);
        assert!((s(5.0) - 9.0).abs() < 1e-12);
        // Von Mises 11 kPa: only element 3 (12 kPa); 10.9 kPa does not count.
        let v = t.injured_volume_now(Criterion::VonMises);
        assert!((v.percent - 40.0).abs() < 1e-12);
        // Per-element injury flags and first times.
        let r = &t.state().elements;
        assert_eq!(r[0].injured_at, [Some(1e-3), None, None]);
        assert_eq!(r[1].injured_at, [Some(2e-3), Some(2e-3), None]);
        assert_eq!(r[3].injured_at, [None, Some(1e-3), Some(1e-3)]);
        assert_eq!(
            t.element_field(Field::Injured(Criterion::Pressure), -1.0),
            vec![1.0, 1.0, 0.0, 0.0]
        );
    }

    #[test]
    fn running_maxima_peaks_csdm_and_percentile() {
        let t = history();
        let r = &t.state().elements;
        assert_eq!(r[0].max_pressure, 180e3);
        assert_eq!(r[0].min_pressure, 0.0);
        assert_eq!(r[3].min_pressure, -200e3);
        assert_eq!(r[1].max_strain, 0.26);
        assert_eq!(r[2].max_strain_rate, 30.0);
        assert_eq!(r[1].max_von_mises, 10.9e3);
        assert_eq!(r[2].current.strain_rate, -3.0);
        assert_eq!(t.element_field(Field::Pressure, 0.0)[1], 174e3);
        // Coup: 180 kPa in element 0 at 1 ms; contrecoup −200 kPa in element 3 at 1 ms.
        let s = t.summary();
        assert_eq!(
            s.coup,
            Some(PeakEvent {
                value: 180e3,
                element: 0,
                time: 1e-3
            })
        );
        assert_eq!(
            s.contrecoup,
            Some(PeakEvent {
                value: -200e3,
                element: 3,
                time: 1e-3
            })
        );
        // Peak MPS per element: 0.03 (1 mL), 0.26 (2 mL), 0.06 (3 mL), 0.16 (4 mL).
        // CSDM15: elements 1 and 3 → 6/10; CSDM25: element 1 → 2/10.
        assert!((s.csdm[0] - 0.6).abs() < 1e-12);
        assert!((s.csdm[1] - 0.2).abs() < 1e-12);
        // Sorted peaks 0.03 (1), 0.06 (3 → 4 mL), 0.16 (4 → 8 mL), 0.26 (2 → 10 mL): the
        // 95th percentile needs 9.5 mL → 0.26; the 50th needs 5 mL → 0.16; the 40th 4 mL
        // exactly → 0.06.
        assert_eq!(s.mps95, 0.26);
        assert_eq!(t.strain_percentile(0.5).unwrap(), 0.16);
        assert_eq!(t.strain_percentile(0.4).unwrap(), 0.06);
        assert_eq!(t.strain_percentile(0.05).unwrap(), 0.03);
        assert!(t.strain_percentile(0.0).is_err());
        assert!(t.strain_percentile(1.5).is_err());
        assert_eq!(s.max_strain, 0.26);
        assert_eq!(s.max_strain_rate, 30.0);
        assert_eq!(s.max_von_mises, 12e3);
        assert_eq!(s.samples, 3);
        assert_eq!(s.time, 2e-3);
    }

    #[test]
    fn magnitude_pressure_criterion_counts_tension() {
        let o = TrackerOptions {
            pressure_criterion: PressureCriterion::Magnitude,
            ..TrackerOptions::default()
        };
        let mut t = InjuryTracker::from_volumes(vec![1e-6, 1e-6], o).unwrap();
        t.record(0.0, &[m(-180e3, 0.0, 0.0, 0.0), m(-170e3, 0.0, 0.0, 0.0)])
            .unwrap();
        assert!((t.injured_volume_now(Criterion::Pressure).millilitres - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_samples_are_refused_and_leave_the_state() {
        let mut t = history();
        let before = t.state().clone();
        let ok = [m(0.0, 0.0, 0.0, 0.0); 4];
        let e = t.record(1e-3, &ok).unwrap_err();
        assert!(matches!(e, InjuryError::TimeNotIncreasing { .. }), "{e}");
        let mut bad = ok;
        bad[2].jacobian = -0.1;
        let e = t.record(3e-3, &bad).unwrap_err();
        assert!(e.to_string().contains("element 2 inverted"), "{e}");
        let mut bad = ok;
        bad[1].von_mises = f64::NAN;
        let e = t.record(3e-3, &bad).unwrap_err();
        assert!(e.to_string().contains("von Mises"), "{e}");
        assert!(t.record(3e-3, &ok[..3]).is_err());
        assert_eq!(t.state(), &before);
    }

    #[test]
    fn state_round_trips_through_serde() {
        let t = history();
        let json = serde_json::to_string(t.state()).unwrap();
        let back: InjuryState = serde_json::from_str(&json).unwrap();
        assert_eq!(&back, t.state());
        let mut fresh =
            InjuryTracker::from_volumes(vec![1e-6, 2e-6, 3e-6, 4e-6], TrackerOptions::default())
                .unwrap();
        fresh.restore(back.clone()).unwrap();
        assert_eq!(fresh.summary(), t.summary());
        let mut small = InjuryTracker::from_volumes(vec![1e-6], TrackerOptions::default()).unwrap();
        assert!(small.restore(back).is_err());
        fresh.reset();
        assert_eq!(fresh.state().samples, 0);
    }

    #[test]
    fn selection_by_structure_key() {
        let table = StructureTable::default_table();
        let id = |k: &str| table.id(k).unwrap();
        let structure = [
            id("skull_table"),
            id("cerebrum_grey_matter"),
            id("csf"),
            id("pons"),
            id("cerebellum_white_matter"),
            id("spinal_cord"),
        ];
        let s = Selection::brain(&structure, &table).unwrap();
        assert_eq!(s.elements(), &[1, 3, 4]);
        let s = Selection::by_structure(&structure, &table, &["csf", "skull_table"]).unwrap();
        assert_eq!(s.elements(), &[0, 2]);
        let e = Selection::by_structure(&structure, &table, &["brain"]).unwrap_err();
        assert!(e.to_string().contains("\"brain\""), "{e}");
        let e = Selection::by_structure(&structure, &table, &["eyes"]).unwrap_err();
        assert!(matches!(e, InjuryError::EmptySelection(_)));
        let s = Selection::from_elements("mine", vec![5, 2, 5]).unwrap();
        assert_eq!(s.elements(), &[2, 5]);
        assert!(Selection::from_elements("none", vec![]).is_err());
    }
}
