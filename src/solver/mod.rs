//! Explicit dynamics: element kernels and the central-difference integrator on plain arrays.
//!
//! - [`hex8`]: one-point hexahedron (Flanagan–Belytschko mean gradient) with stiffness-form
//!   hourglass control.
//! - [`tet4`]: linear tetrahedron geometry; the average-nodal-pressure formulation against
//!   volumetric locking is in [`explicit`].
//! - [`tet10`]: quadratic tetrahedron (P2/P0 or P2/P1 mixed F-bar, HRZ mass,
//!   eigenvalue-bound step, 6-node face loads), mixed with tet4 through mid-side ties
//!   ([`explicit`]); [`tet10_composite`]: the default formulation on the same 10 nodes,
//!   8 linear sub-tetrahedra with a P1 nodal pressure and row-sum masses
//!   ([`Tet10Formulation`]).
//! - [`explicit`]: [`Mesh`], [`Model`] (set-up, masses, stable step, element loops, the
//!   leapfrog step), [`SolverState`] (serde) and [`Scratch`].
//! - [`membrane`]: membrane shells (constant-strain triangle, 2×2-Gauss quad) with the
//!   Ogden and HGO membrane materials.
//! - [`from_mesh`]: the mesher's mesh and the material library to the solver's arrays.
//! - [`loads`]: force patch and planar incident-wave (blast) pressure on the exterior.
//! - [`contact`]: a rigid impactor with a pad (node-to-surface penalty), impact site.
//! - [`block`]: structured block meshes for tests and benchmarks.
//!
//! Units: SI (m, kg, s, N, Pa, J). The formulas are in each module's documentation.
//!
//! ```
//! use headmodel::material::{Material, MaterialLibrary};
//! use headmodel::solver::{block, Mesh, Model, SolverConfig};
//!
//! let lib = MaterialLibrary::default();
//! let Material::Solid(brain) = lib.get("brain_white").unwrap().clone() else { panic!() };
//! let n = [4, 4, 4];
//! let hex = block::hexahedra(n);
//! let mesh = Mesh {
//!     nodes: block::nodes(n, [0.004; 3]), // 1 mm cubes
//!     hex_material: vec![0; hex.len()],
//!     hex,
//!     ..Mesh::default()
//! };
//! let model = Model::new(mesh, vec![brain], SolverConfig::default()).unwrap();
//! let mut state = model.initial_state();
//! let mut scratch = model.scratch();
//! // 100 steps with a 1 N push in +x on node 0.
//! model.run(&mut state, &mut scratch, 100, |_t, f| f[0] = [1.0, 0.0, 0.0]).unwrap();
//! assert_eq!(state.step, 100);
//! assert!(state.energies.balance_error_percent() < 1e-6);
//! ```

pub mod block;
pub mod contact;
pub mod error;
pub mod explicit;
pub mod from_mesh;
pub mod hex8;
mod hex_modal;
mod kernel;
pub mod loads;
pub mod membrane;
pub mod tet10;
pub mod tet10_composite;
pub mod tet4;

pub use contact::{impact_site, ImpactSite, Impactor, ImpactorFace, ImpactorState, PadLaw};
pub use error::{ElementKind, SolverError};
pub use explicit::{
    BulkViscosity, Energies, MassScaling, MassScalingReport, Mesh, Model, Scratch, SolverConfig,
    SolverState, Tet10Formulation, TetFormulation, VelocityConstraint,
};
pub use from_mesh::{
    added_mass_per_structure, from_mesh, from_mesh_with, gas_free_quadratic,
    hourglass_per_structure, solver_element_index, solver_structure, ConversionOptions,
    ConversionSummary, SolverInput,
};
pub use loads::{
    facet_midsides, ForceHistory, ForcePatch, IncidentWave, LoadError, PressureHistory,
};
pub use membrane::Membranes;
