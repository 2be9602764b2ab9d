//! The FMU packager of HeadModel.
//!
//! Empty until the FMU issue (issue 7) lands.
