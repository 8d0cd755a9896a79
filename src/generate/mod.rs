//! Generated grids for benchmarks, scaling studies and property tests, from one random
//! generator ([`rng`]): realistic meshed overlay grids of any size ([`overlay`], the command
//! line's `generate`), and the older ring-and-chord grids with their PFC helpers ([`meshed`]).
//! Both build [`crate::GridParts`] and validate them like any case; [`crate::to_toml`] writes them.

pub mod meshed;
pub mod overlay;
pub mod rng;

pub use meshed::{insert_pfcs, meshed_grid, targets_from_blocked, TargetsError};
pub use overlay::{generate, GenerateError, GenerateOptions, MAX_GENERATED_BUSES};
pub use rng::SplitMix64;
