//! Interoperability: voltage levels and DC/DC converters, outages, the droop deadband, and MATACDC
//! import and export (one test binary, one module per topic).

#[path = "../common/mod.rs"]
mod common;

mod folder;
mod interop;
mod matacdc;
