//! The `(perception, action)` pairs an [`Smm`](super::Smm) has columns for.
//!
//! Only the pairs the training traces hold get a column, sorted by `x |Y| + y`: a machine's
//! tables grow with the data, never with `|X| |Y|` (ring8's 256 perceptions, a robot's `6^12`),
//! and on the thesis's schema every ordering and tie-break of the merging is the one the pair code
//! `5 x + y` gives. iohmm's [`Alphabet`](super::super::iohmm::Alphabet) does not fit: it keeps a
//! row per perception with all `|Y|` actions, and every perception of a small schema.
//!
//! A pair without a column (an unseen pair, or the schema's unknown perception) has no count and
//! no transition anywhere: the machine falls back on its context model and re-synchronises at the
//! start, as for any missing transition.

use crate::trace::Trace;
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use std::ops::Range;

/// No column.
pub(super) const NO_PAIR: u32 = u32::MAX;

/// The most perception codes for which the lookup is a table by code rather than a search: a
/// table of this size costs nothing beside a machine, and scoring looks up every step.
const DENSE_CODES: u32 = 4096;

/// The columns of a machine (see the module notes).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Pairs {
    actions: usize,
    /// The perception codes that have pairs, ascending: the machine's inputs.
    perceptions: Vec<u32>,
    /// Per input, its first pair; one past the last pair at the end.
    starts: Vec<u32>,
    /// Per pair, its action.
    action: Vec<u8>,
    /// Per pair, its input.
    input: Vec<u32>,
    /// Per input and action (`i |Y| + y`), its pair or [`NO_PAIR`]: at most `|Y|` per pair.
    slots: Vec<u32>,
    /// For a schema of at most [`DENSE_CODES`] perceptions, per perception code its input or
    /// [`NO_PAIR`] (else a binary search in `perceptions`).
    by_code: Option<Vec<u32>>,
}

impl Pairs {
    /// The pairs of schema perceptions in `traces`, each observation of the unknown perception
    /// left out.
    pub(super) fn of_traces(schema: &Schema, traces: &[Trace]) -> Pairs {
        let ny = schema.action_count() as u64;
        let known = schema.perception_count();
        let codes = traces
            .iter()
            .flat_map(|t| &t.observations)
            .filter(|o| o.perception.code() < known && o.action.index() < ny as usize)
            .map(|o| u64::from(o.perception.code()) * ny + u64::from(o.action.code()));
        Pairs::from_codes(schema, codes)
    }

    /// The pairs of codes `x |Y| + y` of `schema`'s perceptions and actions, in any order,
    /// repeats allowed.
    pub(super) fn from_codes(schema: &Schema, codes: impl IntoIterator<Item = u64>) -> Pairs {
        Pairs::of_codes(schema.action_count(), schema.perception_count(), codes)
    }

    /// [`Pairs::from_codes`] for `actions` actions (at most [`MAX_ACTIONS`]) and `known`
    /// perception codes.
    fn of_codes(actions: usize, known: u32, codes: impl IntoIterator<Item = u64>) -> Pairs {
        debug_assert!((1..=MAX_ACTIONS).contains(&actions));
        let mut codes: Vec<u64> = codes.into_iter().collect();
        codes.sort_unstable();
        codes.dedup();
        let ny = actions as u64;
        let mut p = Pairs {
            actions,
            perceptions: Vec::new(),
            starts: Vec::new(),
            action: Vec::with_capacity(codes.len()),
            input: Vec::with_capacity(codes.len()),
            slots: Vec::new(),
            by_code: None,
        };
        for (i, &c) in codes.iter().enumerate() {
            let x = (c / ny) as u32;
            if p.perceptions.last() != Some(&x) {
                p.perceptions.push(x);
                p.starts.push(i as u32);
            }
            p.action.push((c % ny) as u8);
            p.input.push(p.perceptions.len() as u32 - 1);
        }
        p.starts.push(codes.len() as u32);
        p.slots = vec![NO_PAIR; p.perceptions.len() * actions];
        for (k, (&i, &y)) in p.input.iter().zip(&p.action).enumerate() {
            p.slots[i as usize * actions + usize::from(y)] = k as u32;
        }
        if known <= DENSE_CODES {
            let mut by_code = vec![NO_PAIR; known as usize];
            for (i, &x) in p.perceptions.iter().enumerate() {
                if let Some(slot) = by_code.get_mut(x as usize) {
                    *slot = i as u32;
                }
            }
            p.by_code = Some(by_code);
        }
        p
    }

    /// `P`, the number of pairs.
    #[inline]
    pub(super) fn len(&self) -> usize {
        self.action.len()
    }

    /// `|Y|`.
    #[inline]
    pub(super) fn actions(&self) -> usize {
        self.actions
    }

    /// The number of perceptions that have pairs.
    pub(super) fn inputs(&self) -> usize {
        self.perceptions.len()
    }

    /// The input of perception `x`, if it has pairs.
    #[inline]
    pub(super) fn input_of(&self, x: Perception) -> Option<usize> {
        match &self.by_code {
            Some(t) => match t.get(x.index()) {
                Some(&i) if i != NO_PAIR => Some(i as usize),
                _ => None,
            },
            None => self.perceptions.binary_search(&x.code()).ok(),
        }
    }

    /// The perception of input `i`.
    pub(super) fn perception(&self, i: usize) -> Perception {
        Perception::new(self.perceptions[i])
    }

    /// The pairs of input `i`, ascending by action.
    #[inline]
    pub(super) fn range(&self, i: usize) -> Range<usize> {
        self.starts[i] as usize..self.starts[i + 1] as usize
    }

    /// The action of pair `p`.
    #[inline]
    pub(super) fn action(&self, p: usize) -> Action {
        Action::new(self.action[p])
    }

    /// The input of pair `p`.
    #[inline]
    pub(super) fn input(&self, p: usize) -> usize {
        self.input[p] as usize
    }

    /// The pair of `y` at input `i` (`None`: an unknown perception), or [`NO_PAIR`].
    #[inline]
    pub(super) fn pair_at(&self, i: Option<usize>, y: Action) -> u32 {
        match i {
            Some(i) if y.index() < self.actions => self.slots[i * self.actions + y.index()],
            _ => NO_PAIR,
        }
    }

    /// The pair `(x, y)`, or [`NO_PAIR`].
    #[inline]
    pub(super) fn pair(&self, x: Perception, y: Action) -> u32 {
        self.pair_at(self.input_of(x), y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pairs_are_sorted_by_code_and_grouped_by_perception() {
        // |Y| = 3: codes 3 x + y of (7, 2), (1, 0), (7, 0), (1, 0) again.
        for known in [8, DENSE_CODES + 1] {
            let p = Pairs::of_codes(3, known, [23, 3, 21, 3]);
            assert_eq!(p.len(), 3);
            assert_eq!(p.inputs(), 2);
            assert_eq!(p.perception(0), Perception::new(1));
            assert_eq!(p.perception(1), Perception::new(7));
            assert_eq!(p.range(0), 0..1);
            assert_eq!(p.range(1), 1..3);
            assert_eq!(p.pair(Perception::new(7), Action::new(0)), 1);
            assert_eq!(p.pair(Perception::new(7), Action::new(2)), 2);
            assert_eq!((p.input(2), p.action(2)), (1, Action::new(2)));
            assert_eq!(p.pair(Perception::new(7), Action::new(1)), NO_PAIR);
            assert_eq!(p.pair(Perception::new(2), Action::new(0)), NO_PAIR);
            assert_eq!(p.input_of(Perception::new(2)), None);
            assert_eq!(p.input_of(Perception::new(9)), None);
            assert_eq!(p.pair(Perception::new(7), Action::new(5)), NO_PAIR);
        }
        let none = Pairs::of_codes(3, 8, []);
        assert_eq!((none.len(), none.inputs()), (0, 0));
        assert_eq!(none.pair(Perception::new(0), Action::new(0)), NO_PAIR);
    }
}
