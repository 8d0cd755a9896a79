//! Input and output files: TOML cases ([`toml`]), MATACDC cases ([`matacdc`]), time-series
//! profiles ([`profile`]), all read through one capped, UTF-8-checked reader ([`read`]).

pub mod matacdc;
pub mod profile;
pub mod read;
pub mod toml;

pub use read::{MAX_FILE_BYTES, STDIN_NAME};
