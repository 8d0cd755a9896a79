//! The validated grid, in engineering units, with element ids: the case as a user wrote it.
//!
//! - [`elements`]: buses, lines, PFCs and DC/DC converters, their kinds, modes and defaults;
//! - [`ids`]: typed indices ([`BusIx`], [`LineIx`], [`PfcIx`], [`DcdcIx`]);
//! - [`grid`]: [`Grid`] (validated, with every reference resolved) and [`GridParts`] (all its
//!   fields, for building and editing);
//! - [`dynamics`]: the averaged model's parameters (`[dynamics]` tables);
//! - [`builder`]: [`GridBuilder`], a grid in code;
//! - [`overrides`]: [`PfcOverride`], the command line's `--pfc ID=...`;
//! - [`validate`]: the checks, by concern.
//!
//! Sign convention: a bus power is the net injection **into the DC grid**, positive for generation.

pub mod builder;
pub mod dynamics;
pub mod elements;
pub mod grid;
pub mod ids;
pub mod overrides;
pub mod validate;

pub use builder::GridBuilder;
pub use elements::{
    Bus, BusKind, ControlledLine, Dcdc, DcdcMode, Limit, Line, LineKind, Pfc, PfcMode, Resistance,
    DEFAULT_N_H_MAX, DEFAULT_V_LIMITS_PU,
};
pub use grid::{Grid, GridParts};
pub use ids::{BusIx, Converter, DcdcIx, ElementIx, LineIx, PfcIx};
pub use overrides::{PfcOverride, PfcSetting};
