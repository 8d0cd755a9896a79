//! `hvdcflow smallsignal`: modes and PFC loop margins (filled in with the analysis).

use crate::args::Smallsignal;
use crate::exit::{Failure, Outcome};
use crate::output::Sink;

pub fn run(a: &Smallsignal, sink: &Sink) -> Result<Outcome, Failure> {
    let _ = (a, sink);
    Err(Failure::usage("smallsignal: not built yet"))
}
