//! Sparse count stores keyed by packed contexts, and the fast hasher they use.
//!
//! A learner's memory must grow with the contexts it has seen, never with `|Q|` (a memory of six
//! perceptions and five actions has `16^6 * 5^5` contexts). The automata count into
//! [`SparseCounts`]: events packed into integers, sorted and run-length encoded into flat arrays with
//! `u32` counts, found through a bucket index on a bijective mix of the key ([`mix`]). That is about
//! 19 bytes per distinct `(context, label)` against the 100+ of a hash map of rows, and sorting 10M
//! keys is faster than 10M hash-map updates that miss the cache. [`ContextRows`] and [`CountMap`]
//! (hash maps with [`FxHasher`], our own copy of the rustc/Firefox hasher) remain for growing
//! stores. The hasher's `finish` folds a 128-bit product so the bucket index (low bits in
//! hashbrown) depends on every input bit.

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

/// A bijective mix of the low `bits` bits of `x` (arithmetic mod `2^bits`): xor-shifts carry high
/// bits down, odd multipliers carry low bits up. Sorting by the mixed key spreads any set of contexts
/// evenly over the key range, so a bucket index on the top bits stays balanced whatever the traces.
#[inline]
pub fn mix(x: u64, bits: u32) -> u64 {
    let m = low_mask(bits);
    let s = bits.div_ceil(2);
    let mut h = x & m;
    h ^= h >> s;
    h = h.wrapping_mul(MIX_K1) & m;
    h ^= h >> s;
    h = h.wrapping_mul(MIX_K2) & m;
    h ^ h >> s
}

/// The inverse of [`mix`] on `bits` bits.
pub fn unmix(h: u64, bits: u32) -> u64 {
    let m = low_mask(bits);
    let s = bits.div_ceil(2);
    let mut x = unshift(h & m, s, bits);
    x = x.wrapping_mul(inverse(MIX_K2)) & m;
    x = unshift(x, s, bits);
    x = x.wrapping_mul(inverse(MIX_K1)) & m;
    unshift(x, s, bits)
}

const MIX_K1: u64 = 0xbf58_476d_1ce4_e5b9;
const MIX_K2: u64 = 0x94d0_49bb_1331_11eb;

fn low_mask(bits: u32) -> u64 {
    if bits >= 64 {
        u64::MAX
    } else {
        (1u64 << bits) - 1
    }
}

/// Undoes `y = x ^ (x >> s)` on `bits` bits.
fn unshift(y: u64, s: u32, bits: u32) -> u64 {
    if s == 0 {
        return y;
    }
    let mut x = y;
    let mut done = s;
    while done < bits {
        x = y ^ (x >> s);
        done += s;
    }
    x
}

/// The inverse of an odd `k` mod `2^64` (Newton's iteration doubles the correct bits each step);
/// it is also the inverse mod any smaller power of two.
const fn inverse(k: u64) -> u64 {
    let mut inv = k;
    let mut i = 0;
    while i < 6 {
        inv = inv.wrapping_mul(2u64.wrapping_sub(k.wrapping_mul(inv)));
        i += 1;
    }
    inv
}

/// A packed `(mixed key, label)` sort key: `u64` when the key and label bits fit, else `u128`.
pub trait PackedKey: Copy + Ord {
    fn pack(hashed: u64, label: u64, label_bits: u32) -> Self;
    fn unpack(self, label_bits: u32) -> (u64, u64);
}

impl PackedKey for u64 {
    #[inline]
    fn pack(hashed: u64, label: u64, label_bits: u32) -> u64 {
        hashed << label_bits | label
    }
    #[inline]
    fn unpack(self, label_bits: u32) -> (u64, u64) {
        (self >> label_bits, self & low_mask(label_bits))
    }
}

impl PackedKey for u128 {
    #[inline]
    fn pack(hashed: u64, label: u64, label_bits: u32) -> u128 {
        u128::from(hashed) << label_bits | u128::from(label)
    }
    #[inline]
    fn unpack(self, label_bits: u32) -> (u64, u64) {
        (
            (self >> label_bits) as u64,
            self as u64 & low_mask(label_bits),
        )
    }
}

/// The integer a [`SparseCounts`] stores its labels in: `u8` keeps the thesis's store at one byte
/// per label, `u64` takes the labels of a rich schema (a next perception of up to 32 bits).
pub trait Label: Copy + Eq + Default + std::fmt::Debug {
    /// The label of a value that fits (the caller sized the type for its label bits).
    fn of(v: u64) -> Self;
    fn get(self) -> u64;
}

impl Label for u8 {
    #[inline]
    fn of(v: u64) -> u8 {
        debug_assert!(v <= u64::from(u8::MAX));
        v as u8
    }
    #[inline]
    fn get(self) -> u64 {
        u64::from(self)
    }
}

impl Label for u64 {
    #[inline]
    fn of(v: u64) -> u64 {
        v
    }
    #[inline]
    fn get(self) -> u64 {
        self
    }
}

/// The most keys [`SparseCounts::find_many`] takes at once.
pub const FIND_BLOCK: usize = 32;

/// Counts of `(key, label)` pairs (a context and a small label such as an action), built once from
/// sorted data and read-only after. Keys are stored mixed ([`mix`]) and in ascending mixed order,
/// each key's labels in a contiguous run; a bucket index on the top bits of the mixed key finds a
/// key's row with one read of the index and a short scan. Per key: 8 bytes of mixed key, 4 of run
/// start, about 2 of index; per `(key, label)`: the label (1 byte as `u8`, 8 as `u64`, see
/// [`Label`]) and 4 bytes of count.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SparseCounts<L = u8> {
    bits: u32,
    hashed: Vec<u64>,
    /// Row `r`'s labels and counts are at `starts[r] .. starts[r + 1]`.
    starts: Vec<u32>,
    labels: Vec<L>,
    counts: Vec<u32>,
    /// `buckets[b]` is the first row whose mixed key has top bits `>= b`; `buckets.len() = 2^ib + 1`.
    buckets: Vec<u32>,
    index_bits: u32,
}

impl<L: Label> SparseCounts<L> {
    /// Counts from `(packed (mix(key), label), count)` in ascending packed order (equal pairs are
    /// added up); `bits` is the width of the keys, `label_bits` that of the labels.
    pub fn from_sorted_runs<K: PackedKey>(
        bits: u32,
        label_bits: u32,
        runs: impl IntoIterator<Item = (K, u32)>,
    ) -> std::result::Result<SparseCounts<L>, String> {
        let mut s = SparseCounts {
            bits,
            hashed: Vec::new(),
            starts: Vec::new(),
            labels: Vec::new(),
            counts: Vec::new(),
            buckets: Vec::new(),
            index_bits: 0,
        };
        let mut last: Option<K> = None;
        for (k, c) in runs {
            if last == Some(k) {
                let n = s.counts.last_mut().expect("a previous count");
                *n = n.checked_add(c).ok_or_else(overflow)?;
                continue;
            }
            if last.is_some_and(|l| l > k) {
                return Err("packed counts not in ascending order".into());
            }
            let (h, label) = k.unpack(label_bits);
            if s.hashed.last() != Some(&h) {
                s.starts.push(row_number(s.labels.len()));
                s.hashed.push(h);
            }
            s.labels.push(L::of(label));
            s.counts.push(c);
            last = Some(k);
        }
        s.starts.push(row_number(s.labels.len()));
        s.build_index();
        s.hashed.shrink_to_fit();
        s.starts.shrink_to_fit();
        s.labels.shrink_to_fit();
        s.counts.shrink_to_fit();
        Ok(s)
    }

    /// Counts of events: every packed `(mix(key), label)` in `keys` counts one (sorts `keys`).
    pub fn from_events<K: PackedKey>(
        bits: u32,
        label_bits: u32,
        mut keys: Vec<K>,
    ) -> std::result::Result<SparseCounts<L>, String> {
        keys.sort_unstable();
        SparseCounts::from_sorted_runs(bits, label_bits, keys.into_iter().map(|k| (k, 1)))
    }

    fn build_index(&mut self) {
        let n = self.hashed.len();
        // About two keys per bucket, and never more buckets than the key space has values.
        let ib = (usize::BITS - (n / 2).leading_zeros())
            .min(self.bits)
            .min(30);
        self.index_bits = ib;
        let shift = self.bits - ib;
        let mut buckets = Vec::with_capacity((1usize << ib) + 1);
        let mut r = 0usize;
        for b in 0..=(1u64 << ib) {
            while r < n && (self.hashed[r] >> shift) < b {
                r += 1;
            }
            buckets.push(row_number(r));
        }
        self.buckets = buckets;
    }

    /// The width of the keys in bits.
    pub fn bits(&self) -> u32 {
        self.bits
    }

    /// Number of distinct keys.
    pub fn len(&self) -> usize {
        self.hashed.len()
    }

    pub fn is_empty(&self) -> bool {
        self.hashed.is_empty()
    }

    /// The row of a key, if it was counted.
    #[inline]
    pub fn find(&self, key: u64) -> Option<usize> {
        if self.hashed.is_empty() {
            return None;
        }
        let h = mix(key, self.bits);
        let b = (h >> (self.bits - self.index_bits)) as usize;
        let (lo, hi) = (self.buckets[b] as usize, self.buckets[b + 1] as usize);
        self.hashed[lo..hi]
            .iter()
            .position(|&x| x == h)
            .map(|i| lo + i)
    }

    /// The rows of up to [`FIND_BLOCK`] keys at once into `rows`, `usize::MAX` for a key not
    /// counted. Each link of a lookup (bucket, mixed keys, row start) is prefetched a pass ahead, so
    /// that on a store larger than the cache the misses of the different keys overlap.
    pub fn find_many(&self, keys: &[u64], rows: &mut [usize]) {
        let n = keys.len();
        assert!(
            n <= FIND_BLOCK && rows.len() >= n,
            "at most FIND_BLOCK keys"
        );
        if self.hashed.is_empty() {
            rows[..n].fill(usize::MAX);
            return;
        }
        let shift = self.bits - self.index_bits;
        let mut h = [0u64; FIND_BLOCK];
        let mut hi = [0usize; FIND_BLOCK];
        for s in 0..n {
            h[s] = mix(keys[s], self.bits);
            rows[s] = (h[s] >> shift) as usize;
            prefetch(&self.buckets, rows[s]);
        }
        for s in 0..n {
            let b = rows[s];
            (rows[s], hi[s]) = (self.buckets[b] as usize, self.buckets[b + 1] as usize);
            prefetch(&self.hashed, rows[s]);
        }
        for s in 0..n {
            let lo = rows[s];
            rows[s] = self.hashed[lo..hi[s]]
                .iter()
                .position(|&x| x == h[s])
                .map_or(usize::MAX, |i| lo + i);
            prefetch(&self.starts, rows[s]);
        }
    }

    /// Prefetches the labels and counts of row `r` (see [`SparseCounts::find_many`]).
    #[inline]
    pub fn prefetch_row(&self, r: usize) {
        let start = self.starts[r] as usize;
        prefetch(&self.labels, start);
        prefetch(&self.counts, start);
    }

    /// The key of row `r`.
    pub fn key(&self, r: usize) -> u64 {
        unmix(self.hashed[r], self.bits)
    }

    /// `(label, count)` of row `r`, labels ascending.
    #[inline]
    pub fn row(&self, r: usize) -> impl Iterator<Item = (u64, u32)> + '_ {
        let (lo, hi) = (self.starts[r] as usize, self.starts[r + 1] as usize);
        self.labels[lo..hi]
            .iter()
            .map(|l| l.get())
            .zip(self.counts[lo..hi].iter().copied())
    }

    /// The count of `(key of row r, label)`.
    #[inline]
    pub fn count(&self, r: usize, label: u64) -> u32 {
        self.row(r).find(|p| p.0 == label).map_or(0, |p| p.1)
    }

    /// Rows in key order: `(key, row)`.
    pub fn sorted_rows(&self) -> Vec<(u64, usize)> {
        let mut v: Vec<(u64, usize)> = (0..self.len()).map(|r| (self.key(r), r)).collect();
        v.sort_unstable_by_key(|p| p.0);
        v
    }

    /// The heap bytes held (capacities, not lengths).
    pub fn heap_bytes(&self) -> usize {
        self.hashed.capacity() * 8
            + self.starts.capacity() * 4
            + self.labels.capacity() * size_of::<L>()
            + self.counts.capacity() * 4
            + self.buckets.capacity() * 4
    }
}

fn overflow() -> String {
    "a count exceeds 2^32 - 1 (traces of more than 4 billion observations are not supported)".into()
}

/// Asks the CPU to fetch the cache line of `slice[i]` (out of range: nothing) without waiting for
/// it: a block of lookups prefetches each link of its chains a pass ahead, so that the misses of
/// different lookups overlap.
#[inline(always)]
pub fn prefetch<T>(slice: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if i < slice.len() {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        // SAFETY: SSE is part of the x86_64 baseline, and a prefetch only hints the cache: it
        // reads nothing and cannot fault (the address is in bounds anyway).
        unsafe { _mm_prefetch::<_MM_HINT_T0>(slice[i..].as_ptr().cast::<i8>()) };
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = (slice, i);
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
    fn mix_is_a_bijection_on_every_width() {
        for bits in [1u32, 2, 5, 7, 8, 13, 31, 45, 56, 63, 64] {
            let m = low_mask(bits);
            let mut seen = std::collections::HashSet::new();
            for i in 0..2000u64 {
                let x = i.wrapping_mul(0x9e37_79b9_7f4a_7c15) & m;
                let h = mix(x, bits);
                assert!(h <= m, "bits {bits}: {h} out of range");
                assert_eq!(unmix(h, bits), x, "bits {bits}");
                seen.insert((x, h));
            }
            if bits <= 8 {
                let all: std::collections::HashSet<u64> = (0..=m).map(|x| mix(x, bits)).collect();
                assert_eq!(all.len() as u64, m + 1, "bits {bits}");
            }
        }
    }

    #[test]
    fn sparse_counts_match_a_map_on_random_events() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        for (bits, range) in [(45u32, 1u64 << 45), (10, 1 << 10), (64, u64::MAX), (3, 8)] {
            let mut reference = std::collections::BTreeMap::<(u64, u64), u32>::new();
            let mut keys64 = Vec::new();
            let mut keys128 = Vec::new();
            for _ in 0..5000 {
                let key = rng.random_range(0..range.min(3000)) * (range / 3000).max(1);
                let label: u64 = rng.random_range(0..6);
                *reference.entry((key, label)).or_default() += 1;
                if bits + 3 <= 64 {
                    keys64.push(u64::pack(mix(key, bits), label, 3));
                }
                keys128.push(u128::pack(mix(key, bits), label, 3));
            }
            let mut stores: Vec<SparseCounts> =
                vec![SparseCounts::from_events(bits, 3, keys128).unwrap()];
            if !keys64.is_empty() {
                stores.push(SparseCounts::from_events(bits, 3, keys64).unwrap());
            }
            for s in &stores {
                let mut got = std::collections::BTreeMap::new();
                for (key, r) in s.sorted_rows() {
                    assert_eq!(s.find(key), Some(r));
                    for (label, c) in s.row(r) {
                        got.insert((key, label), c);
                        assert_eq!(s.count(r, label), c);
                    }
                }
                assert_eq!(got, reference, "bits {bits}");
                for probe in 0..200u64 {
                    let key = probe.wrapping_mul(0x2545_f491_4f6c_dd1d) & low_mask(bits);
                    let seen = (0..6).any(|l| reference.contains_key(&(key, l)));
                    assert_eq!(s.find(key).is_some(), seen, "bits {bits}, key {key}");
                }
                assert!(s.heap_bytes() > 0);
            }
        }
        let unsorted = SparseCounts::<u8>::from_sorted_runs(8, 3, [(9u64, 1), (8, 1)]);
        assert!(unsorted.is_err());
        let over = SparseCounts::<u8>::from_sorted_runs(8, 3, [(9u64, u32::MAX), (9, 1)]);
        assert!(over.unwrap_err().contains("2^32"));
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
