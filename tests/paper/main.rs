//! The paper and the CIGRE benchmarks: Tables II and III of the SPDC-PFC paper on CIGRE DCS3, the
//! further cases against the independent Python solver, and the CIGRE B4 test system (one test
//! binary, one module per topic).

#[path = "../common/mod.rs"]
mod common;

mod cigre_b4;
mod independent;
mod table2;
mod table3;
