//! Dynamics: the averaged model, the simulation of the paper's scenarios, the small-signal
//! analysis (one test binary, one module per topic).

mod cli;
mod model;
mod simulate;
mod smallsignal;
