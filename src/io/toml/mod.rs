//! TOML case files: the records that mirror the file ([`records`]), reading with located syntax
//! errors ([`read`]) and a one-pass fast path for the plain subset case files are written in
//! (`fast`), and writing a grid back ([`mod@write`]) so that it reads back equal.

mod fast;
pub mod read;
pub mod records;
pub mod write;

pub use read::{load_case, parse_case};
pub use write::{to_toml, toml_float, toml_string};
