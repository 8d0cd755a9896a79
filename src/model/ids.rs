//! Typed element indices: positions in a [`crate::Grid`]'s element lists (and the matching rows of
//! its per-unit network), kept as distinct types so that a line index cannot be used as a bus
//! index, nor a DC/DC converter's as a PFC's. Ids are resolved to these once, when the grid is
//! validated; a missing id is a validation error, never index 0.

use std::fmt;

/// An id look-up: id → typed index, hashed with rustc's FxHash ([`rustc_hash::FxBuildHasher`]),
/// a word at a time: several times faster than the standard library's SipHash on short ids; the
/// ids come from the case being read, so hash flooding (what SipHash guards against) is not a
/// concern.
pub type IdMap<I> = std::collections::HashMap<String, I, rustc_hash::FxBuildHasher>;

macro_rules! index_type {
    ($(#[$doc:meta])* $name:ident, $what:literal) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
        pub struct $name(pub usize);

        impl $name {
            /// The position as a plain index.
            pub fn index(self) -> usize {
                self.0
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, concat!($what, " #{}"), self.0)
            }
        }
    };
}

index_type!(
    /// Index of a bus (row and column of the conductance matrix G).
    BusIx,
    "bus"
);
index_type!(
    /// Index of a line.
    LineIx,
    "line"
);
index_type!(
    /// Index of a PFC.
    PfcIx,
    "pfc"
);
index_type!(
    /// Index of a DC/DC converter.
    DcdcIx,
    "dcdc"
);

/// Any element, by kind and index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ElementIx {
    /// A bus.
    Bus(BusIx),
    /// A line.
    Line(LineIx),
    /// A PFC.
    Pfc(PfcIx),
    /// A DC/DC converter.
    Dcdc(DcdcIx),
}

/// A two-port converter: a PFC or a DC/DC converter. Both tie their two buses by a ratio
/// (`V_output = (1 + n) · V_input` in per unit); the equations treat them alike, the results and
/// messages name them apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Converter {
    /// A serial-parallel power flow controller.
    Pfc(PfcIx),
    /// A DC/DC converter.
    Dcdc(DcdcIx),
}
