//! The `hvdcflow` binary: bad input and its messages, output formats read as a script reads
//! them, and robustness against hostile input (one test binary, one module per topic).

#[path = "../common/mod.rs"]
mod common;

mod cli;
mod cli_scripts;
mod robustness;
mod tripped;
