//! The fmi2* C ABI of HeadModel.
//!
//! Empty until the FMU issue (issue 7) lands: nothing here is exported yet, and nothing
//! pretends to be an FMU.
