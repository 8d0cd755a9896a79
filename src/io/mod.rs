//! Input and output files: TOML cases ([`toml`]), cases as folders of CSV tables ([`folder`]),
//! MATACDC cases ([`matacdc`]), time-series profiles ([`profile`]), all read through one capped,
//! UTF-8-checked reader ([`read`]).

pub mod csv;
pub mod folder;
pub mod matacdc;
pub mod profile;
pub mod read;
pub mod toml;

pub use read::{MAX_FILE_BYTES, STDIN_NAME};
