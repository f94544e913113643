//! Sparse count stores keyed by packed contexts, and the fast hasher they use.
//!
//! A learner's memory must grow with the contexts it has seen, never with `|Q|` (a memory of six
//! perceptions and five actions has `16^6 * 5^5` contexts). So counts live in hash maps keyed by the
//! packed `u64` context. The keys are small integers whose bits are already well spread, so SipHash
//! (std's default) would be wasted work: [`FxHasher`] is our own copy of the rustc/Firefox hasher
//! (one multiply per word), written here rather than pulled in as a crate. Its `finish` folds a
//! 128-bit product so the bucket index (low bits in hashbrown) depends on every input bit.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};
use std::mem::size_of;

/// FxHash: `h = (h.rotl(5) ^ word) * K` per 64-bit word.
#[derive(Debug, Clone, Copy, Default)]
pub struct FxHasher {
    hash: u64,
}

const FX_K: u64 = 0xf135_7aea_2e62_a9c5;
const FX_FOLD: u64 = 0x9e37_79b9_7f4a_7c15;

impl FxHasher {
    #[inline]
    fn add(&mut self, word: u64) {
        self.hash = (self.hash.rotate_left(5) ^ word).wrapping_mul(FX_K);
    }
}

impl Hasher for FxHasher {
    #[inline]
    fn write(&mut self, bytes: &[u8]) {
        let mut chunks = bytes.chunks_exact(8);
        for c in &mut chunks {
            self.add(u64::from_le_bytes(c.try_into().expect("8-byte chunk")));
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut buf = [0u8; 8];
            buf[..rest.len()].copy_from_slice(rest);
            self.add(u64::from_le_bytes(buf));
        }
    }

    #[inline]
    fn write_u8(&mut self, i: u8) {
        self.add(u64::from(i));
    }

    #[inline]
    fn write_u32(&mut self, i: u32) {
        self.add(u64::from(i));
    }

    #[inline]
    fn write_u64(&mut self, i: u64) {
        self.add(i);
    }

    #[inline]
    fn write_usize(&mut self, i: usize) {
        self.add(i as u64);
    }

    #[inline]
    fn finish(&self) -> u64 {
        // The product's low bits depend only on the input's low bits: fold a full 128-bit product
        // so that every output bit (hashbrown takes the bucket from the low ones) sees every input bit.
        let p = u128::from(self.hash) * u128::from(FX_FOLD);
        (p as u64) ^ (p >> 64) as u64
    }
}

/// Builds [`FxHasher`]s.
pub type FxBuildHasher = BuildHasherDefault<FxHasher>;
/// A `HashMap` with [`FxHasher`].
pub type FxHashMap<K, V> = HashMap<K, V, FxBuildHasher>;

/// The heap bytes of a hashbrown table holding `capacity` entries of `(K, V)`: a power of two of
/// buckets at most 7/8 full, each with one control byte.
pub fn map_heap_bytes<K, V>(capacity: usize) -> usize {
    if capacity == 0 {
        return 0;
    }
    let buckets = if capacity < 8 {
        capacity.next_power_of_two().max(4)
    } else {
        (capacity * 8 / 7).next_power_of_two()
    };
    buckets * (size_of::<(K, V)>() + 1) + 16
}

/// Rows of data per context: a hash index from the packed context to a dense row number, the rows
/// themselves in a `Vec` (so derived tables can be plain vectors aligned with the rows).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ContextRows<R> {
    index: FxHashMap<u64, u32>,
    keys: Vec<u64>,
    rows: Vec<R>,
}

impl<R> ContextRows<R> {
    pub fn new() -> Self {
        ContextRows {
            index: FxHashMap::default(),
            keys: Vec::new(),
            rows: Vec::new(),
        }
    }

    /// Rows from `(context, row)` pairs; the row numbers follow the given order.
    pub fn from_pairs(pairs: Vec<(u64, R)>) -> Self {
        let mut index = FxHashMap::default();
        index.reserve(pairs.len());
        let mut keys = Vec::with_capacity(pairs.len());
        let mut rows = Vec::with_capacity(pairs.len());
        for (k, r) in pairs {
            index.insert(k, row_number(keys.len()));
            keys.push(k);
            rows.push(r);
        }
        ContextRows { index, keys, rows }
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The row number of a context, if it has a row.
    #[inline]
    pub fn find(&self, ctx: u64) -> Option<usize> {
        self.index.get(&ctx).map(|&i| i as usize)
    }

    #[inline]
    pub fn get(&self, ctx: u64) -> Option<&R> {
        self.find(ctx).map(|i| &self.rows[i])
    }

    /// The row of a context, created with `R::default()` when new, and its row number.
    #[inline]
    pub fn entry(&mut self, ctx: u64) -> (usize, &mut R)
    where
        R: Default,
    {
        let next = self.keys.len();
        let i = *self.index.entry(ctx).or_insert_with(|| row_number(next)) as usize;
        if i == next {
            self.keys.push(ctx);
            self.rows.push(R::default());
        }
        (i, &mut self.rows[i])
    }

    /// The context of row `i`.
    pub fn key(&self, i: usize) -> u64 {
        self.keys[i]
    }

    pub fn rows(&self) -> &[R] {
        &self.rows
    }

    /// `(context, row)` in row order.
    pub fn iter(&self) -> impl Iterator<Item = (u64, &R)> {
        self.keys.iter().copied().zip(&self.rows)
    }

    /// `(context, row)` sorted by context.
    pub fn into_sorted(self) -> Vec<(u64, R)> {
        let mut pairs: Vec<(u64, R)> = self.keys.into_iter().zip(self.rows).collect();
        pairs.sort_unstable_by_key(|p| p.0);
        pairs
    }

    pub fn heap_bytes(&self) -> usize {
        map_heap_bytes::<u64, u32>(self.index.capacity())
            + self.keys.capacity() * size_of::<u64>()
            + self.rows.capacity() * size_of::<R>()
    }
}

fn row_number(i: usize) -> u32 {
    // 4 billion distinct contexts would need hundreds of GiB of rows before this could trip.
    u32::try_from(i).expect("more than 2^32 distinct contexts")
}

/// Counts per `u64` key, absent keys counting zero.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CountMap {
    map: FxHashMap<u64, u64>,
}

impl CountMap {
    pub fn new() -> Self {
        CountMap::default()
    }

    #[inline]
    pub fn add(&mut self, key: u64, n: u64) {
        *self.map.entry(key).or_insert(0) += n;
    }

    #[inline]
    pub fn get(&self, key: u64) -> u64 {
        self.map.get(&key).copied().unwrap_or(0)
    }

    pub fn len(&self) -> usize {
        self.map.len()
    }

    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = (u64, u64)> + '_ {
        self.map.iter().map(|(&k, &v)| (k, v))
    }

    /// `(key, count)` sorted by key.
    pub fn sorted(&self) -> Vec<(u64, u64)> {
        let mut v: Vec<(u64, u64)> = self.iter().collect();
        v.sort_unstable_by_key(|p| p.0);
        v
    }

    pub fn heap_bytes(&self) -> usize {
        map_heap_bytes::<u64, u64>(self.map.capacity())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hash::BuildHasher;

    #[test]
    fn rows_keep_first_seen_numbers_and_sort_by_context() {
        let mut rows: ContextRows<u64> = ContextRows::new();
        for k in [30u64, 10, 30, 20, 10, 30] {
            *rows.entry(k).1 += 1;
        }
        assert_eq!(rows.find(30), Some(0));
        assert_eq!(rows.find(10), Some(1));
        assert_eq!(rows.find(99), None);
        assert_eq!(rows.get(30), Some(&3));
        assert_eq!(rows.into_sorted(), vec![(10, 2), (20, 1), (30, 3)]);
    }

    #[test]
    fn count_map_adds_and_sorts() {
        let mut c = CountMap::new();
        c.add(5, 2);
        c.add(1, 1);
        c.add(5, 3);
        assert_eq!(c.get(5), 5);
        assert_eq!(c.get(7), 0);
        assert_eq!(c.sorted(), vec![(1, 1), (5, 5)]);
        assert!(c.heap_bytes() > 0);
    }

    #[test]
    fn fx_hash_spreads_high_bits_into_low_bits() {
        // Keys that differ only in their top bits must not all land in the same low bits.
        let b = FxBuildHasher::default();
        let mut low = std::collections::HashSet::new();
        for i in 0..64u64 {
            low.insert(b.hash_one(i << 58) & 0xFF);
        }
        assert!(low.len() > 32, "only {} distinct low bytes", low.len());
    }
}
