//! Planning studies (sweep, place, contingency) and time series, in the library and through the
//! binary (one test binary, one module per topic).

#[path = "../common/mod.rs"]
mod common;

mod contingency;
mod place_sensitivity;
mod studies;
mod survival;
mod timeseries;
