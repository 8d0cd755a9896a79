//! Typed element indices: positions in a [`crate::Grid`]'s element lists (and the matching rows of
//! its per-unit network), kept as distinct types so that a line index cannot be used as a bus
//! index, nor a DC/DC converter's as a PFC's. Ids are resolved to these once, when the grid is
//! validated; a missing id is a validation error, never index 0.

use std::fmt;

/// The hasher of the id look-ups ([`IdMap`]): a multiply-rotate hash a word (8 bytes) at a time,
/// with the well-mixed high bits of the product rotated into the low bits the table indexes by.
/// Several times faster than the standard library's SipHash on short ids; the ids come from the
/// case being read, so hash flooding (what SipHash guards against) is not a concern.
#[derive(Debug, Default, Clone, Copy)]
pub struct IdHasher(u64);

impl IdHasher {
    /// An odd constant with well-spread bits (the golden ratio's, 2⁶⁴/φ).
    const K: u64 = 0x9e37_79b9_7f4a_7c15;

    fn add(&mut self, word: u64) {
        self.0 = (self.0 ^ word).wrapping_mul(Self::K).rotate_left(29);
    }
}

impl std::hash::Hasher for IdHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            let mut word = [0u8; 8];
            word.copy_from_slice(w);
            self.add(u64::from_le_bytes(word));
        }
        let rest = words.remainder();
        if !rest.is_empty() {
            let mut word = [0u8; 8];
            word[..rest.len()].copy_from_slice(rest);
            // The length keeps "a" and "a\0" apart.
            self.add(u64::from_le_bytes(word) ^ ((rest.len() as u64) << 59));
        }
    }

    fn write_u8(&mut self, b: u8) {
        self.add(u64::from(b));
    }

    fn write_usize(&mut self, n: usize) {
        self.add(n as u64);
    }

    fn finish(&self) -> u64 {
        self.0.wrapping_mul(Self::K)
    }
}

/// An id look-up: id → typed index, hashed with [`IdHasher`].
pub type IdMap<I> = std::collections::HashMap<String, I, std::hash::BuildHasherDefault<IdHasher>>;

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
