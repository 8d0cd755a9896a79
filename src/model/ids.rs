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

/// A typed element index ([`BusIx`], [`LineIx`], [`PfcIx`], [`DcdcIx`]) as a position.
pub(crate) trait ElementIndex: Copy {
    /// The position in the element list.
    fn position(self) -> usize;
}

/// An element with an id.
pub(crate) trait Identified {
    /// The element's id.
    fn id(&self) -> &str;
}

/// An id look-up that keeps no copy of the ids: the 64-bit FxHash of an id → its element's
/// index, the id itself read back from the element list it was built from to confirm a hit. Two distinct
/// ids with the same hash are kept apart: the second goes to a small [`IdMap`] by its text, so a
/// look-up is exact whatever the ids. What this saves over an [`IdMap`] is one heap copy of every
/// id (and its free): a 100,000-bus case has about 260,000 ids.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct IdIndex<I> {
    /// Hash → index, for the first id of each hash.
    by_hash: std::collections::HashMap<u64, I, rustc_hash::FxBuildHasher>,
    /// Ids whose hash an earlier, different id already has.
    collided: IdMap<I>,
}

impl<I> Default for IdIndex<I> {
    fn default() -> Self {
        IdIndex {
            by_hash: Default::default(),
            collided: Default::default(),
        }
    }
}

/// The hash [`IdIndex`] keys an id by.
fn id_hash(id: &str) -> u64 {
    use std::hash::BuildHasher;
    rustc_hash::FxBuildHasher.hash_one(id)
}

/// The id of element `ix` of `list`, what an [`IdIndex`] reads back to confirm a hit.
fn id_at<T: Identified, I: ElementIndex>(list: &[T], ix: I) -> Option<&str> {
    list.get(ix.position()).map(Identified::id)
}

impl<I: ElementIndex> IdIndex<I> {
    /// Room for `n` ids.
    pub(crate) fn reserve(&mut self, n: usize) {
        self.by_hash.reserve(n);
    }

    /// Registers `id` as element `ix` of `list`; `Err(())` when an element registered before
    /// has the same id.
    pub(crate) fn insert<T: Identified>(&mut self, id: &str, ix: I, list: &[T]) -> Result<(), ()> {
        use std::collections::hash_map::Entry;
        match self.by_hash.entry(id_hash(id)) {
            Entry::Vacant(slot) => {
                slot.insert(ix);
                Ok(())
            }
            Entry::Occupied(first) if id_at(list, *first.get()) == Some(id) => Err(()),
            Entry::Occupied(_) => match self.collided.entry(id.to_string()) {
                Entry::Occupied(_) => Err(()),
                Entry::Vacant(slot) => {
                    slot.insert(ix);
                    Ok(())
                }
            },
        }
    }

    /// The index registered for `id` in `list` (the element list the index was built from).
    pub(crate) fn get<T: Identified>(&self, id: &str, list: &[T]) -> Option<I> {
        match self.by_hash.get(&id_hash(id)) {
            Some(&ix) if id_at(list, ix) == Some(id) => Some(ix),
            _ if self.collided.is_empty() => None,
            _ => self.collided.get(id).copied(),
        }
    }
}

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

        impl ElementIndex for $name {
            fn position(self) -> usize {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// An id standing for its element.
    impl Identified for &str {
        fn id(&self) -> &str {
            self
        }
    }

    #[test]
    fn an_id_index_finds_each_id_and_refuses_a_duplicate() {
        let ids = ["B1", "B2", "Bb-A1", "\u{e9}l\u{e9}ment", ""];
        let mut index = IdIndex::default();
        for (k, id) in ids.iter().enumerate() {
            assert_eq!(index.insert(id, BusIx(k), &ids), Ok(()));
        }
        for (k, id) in ids.iter().enumerate() {
            assert_eq!(index.get(id, &ids), Some(BusIx(k)));
        }
        assert_eq!(index.insert("B2", BusIx(9), &ids), Err(()));
        assert_eq!(index.get("B3", &ids), None);
        assert_eq!(index.get("B", &ids), None);
    }

    #[test]
    fn ids_that_share_a_hash_are_kept_apart() {
        // A real 64-bit collision cannot be written down here; the list stands in for one: it
        // says that index 0 (registered for "A") has the id "Z", so "A" arriving again is a
        // different id with the same hash as the first.
        let collide = ["Z", "A", "A"];
        let mut index = IdIndex::default();
        assert_eq!(index.insert("A", BusIx(0), &collide), Ok(()));
        assert_eq!(index.insert("A", BusIx(1), &collide), Ok(()));
        assert_eq!(index.get("A", &collide), Some(BusIx(1)));
        // A third "A" is a duplicate of the second, found among the collided ids.
        assert_eq!(index.insert("A", BusIx(2), &collide), Err(()));
        assert_eq!(index.get("Q", &collide), None);
    }
}
