//! Explicit dynamics: element kernels and the central-difference integrator on plain arrays.
//!
//! - [`hex8`]: one-point hexahedron (Flanagan–Belytschko mean gradient) with stiffness-form
//!   hourglass control.
//! - [`tet4`]: linear tetrahedron geometry; the average-nodal-pressure formulation against
//!   volumetric locking is in [`explicit`].
//! - [`explicit`]: [`Mesh`], [`Model`] (set-up, masses, stable step, element loops, the
//!   leapfrog step), [`SolverState`] (serde) and [`Scratch`].
//! - [`block`]: structured block meshes for tests and benchmarks.
//!
//! Units: SI (m, kg, s, N, Pa, J). The formulas are in each module's documentation.

pub mod block;
pub mod error;
pub mod explicit;
pub mod hex8;
pub mod tet4;

pub use error::{ElementKind, SolverError};
pub use explicit::{
    Energies, Mesh, Model, Scratch, SolverConfig, SolverState, TetFormulation, VelocityConstraint,
};
