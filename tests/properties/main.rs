//! Property tests on random valid grids and mutated cases, and generated overlay grids (one test
//! binary, one module per topic).

#[path = "../common/mod.rs"]
mod common;

mod generate;
mod properties;
