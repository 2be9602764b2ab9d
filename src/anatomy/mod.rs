//! The structure table (paper Table 1) and the default head.

pub mod structures;

pub use structures::{MembraneRule, Structure, StructureError, StructureTable};
