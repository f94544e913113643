//! The frequency tree of windows and its red-blue merging (the structure of an [`Smm`](super::Smm)).
//!
//! **Tree.** Every position `t` of every trace starts a window `(x_t, y_t) (x_{t+1}, y_{t+1}) ...`
//! of at most `depth` pairs (never across a trace's end); the windows are counted together in one
//! tree whose root is the *stationary start*: a node is a sequence `w` of pairs (columns of the
//! machine's [`Pairs`], so a pair's code is its rank among the pairs seen), and its count of
//! `(x, y)` is the number of windows that begin with `w` and continue with `(x, y)`. A node is made
//! only when at least `min_count` windows reach it (FlexFringe's `STATE_COUNT`): a rarer pair is
//! counted in its parent's row but gets no state of its own. The tree is built level by level,
//! each node's windows a contiguous run of starts split by a counting sort on the next pair, so
//! the work is the number of (window, depth) steps that reach a node, with no hashing (the sort's
//! buckets are reset through the pairs a node saw, so a large alphabet costs nothing per node).
//!
//! **Merging.** Alergia's red-blue loop: the root is red; the blue nodes (children of red nodes
//! that are not red) are taken by decreasing count, lowest node number first on ties; a blue node
//! is merged into the first red node it is compatible with, else promoted to red. A merge folds
//! the blue subtree into the red state's (union-find with the red side as representative, counts
//! added, missing children adopted), so loops appear and the machine generalises beyond `depth`.
//!
//! **Compatibility** is a likelihood-ratio (G) test over the whole pair walk of the two subtrees,
//! not Alergia's per-frequency Hoeffding bound: for every input `x` seen at least `min_count`
//! times on both sides, the two action rows (over the schema's `|Y|` actions) form a 2 x K table, `G = 2 sum c ln(c / expected)`,
//! `K - 1` degrees of freedom, where actions seen fewer than `symbol_count` times in the two rows
//! together are pooled into one bin (FlexFringe's `SYMBOL_COUNT`). The merge is refused when the
//! summed `G` exceeds the chi-square quantile of the summed degrees of freedom at level `alpha`.
//! Summing matters here: a hidden mode (ZigZag's side) shows in many rows of a few counts each,
//! which no single-row test can see, and a deterministic behaviour's agreeing rows add no degree
//! of freedom to dilute it.
//!
//! Everything is iterative (explicit stacks and a heap); ties are broken by node number, so the
//! result depends on the data only.

use super::pairs::Pairs;
use crate::world::MAX_ACTIONS;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// No node (a pair counted without a state of its own).
pub(super) const NONE: u32 = u32::MAX;
/// A pair's code in the concatenated sequence, or the break that ends a trace (or a window, at an
/// observation without a pair); in the narrowest width that holds every pair and the break: the
/// tree's build reads the sequence at random, and for a million steps of the thesis's 80 pairs
/// one byte per step keeps it in cache where four would not.
pub(super) trait Symbol: Copy + Eq {
    /// The break, the width's largest value.
    const SEP: Self;
    /// The pairs the width holds, the break excluded.
    const PAIRS: usize;
    /// The pair's code (`p < PAIRS`).
    fn of(p: u32) -> Self;
    fn index(self) -> usize;
}

macro_rules! symbol {
    ($($t:ty),*) => {$(
        impl Symbol for $t {
            const SEP: Self = <$t>::MAX;
            const PAIRS: usize = <$t>::MAX as usize;
            #[inline]
            fn of(p: u32) -> Self {
                debug_assert!((p as usize) < Self::PAIRS);
                p as $t
            }
            #[inline]
            fn index(self) -> usize {
                self as usize
            }
        }
    )*};
}
symbol!(u8, u16, u32);

/// What the merging needs from the learner's settings.
#[derive(Debug, Clone, Copy)]
pub(super) struct MergeSettings {
    pub depth: usize,
    pub min_count: u32,
    pub symbol_count: u32,
    pub alpha: f64,
}

#[derive(Debug, Clone, Copy)]
struct Entry {
    pair: u32,
    count: u64,
    child: u32,
}

/// The tree, then the machine as its merged nodes.
struct Tree<'a> {
    pairs: &'a Pairs,
    /// Per node, its row: one entry per pair seen after it, ascending by pair.
    entries: Vec<Vec<Entry>>,
    /// Per node, the number of windows that reached it (after folds, of its merged nodes).
    total: Vec<u64>,
    parent: Vec<u32>,
    red: Vec<bool>,
    /// The stratified test's accumulators, one per input a walk meets (reused across walks).
    strata: Strata,
}

/// Adds one to `hist` for each step of `level` at its pair in `seq` (the break not counted). Out
/// of line, as [`scatter`], so that the loop keeps its slices in registers.
#[inline(never)]
fn count<S: Symbol>(seq: &[S], level: &[u32], hist: &mut [u32]) {
    for &t in level {
        let p = seq[t as usize];
        if p != S::SEP {
            hist[p.index()] += 1;
        }
    }
}

/// [`count`], noting in `seen` each pair the first time it is counted.
#[inline(never)]
fn count_noting<S: Symbol>(seq: &[S], level: &[u32], hist: &mut [u32], seen: &mut Vec<u32>) {
    for &t in level {
        let p = seq[t as usize];
        if p != S::SEP {
            let c = &mut hist[p.index()];
            if *c == 0 {
                seen.push(p.index() as u32);
            }
            *c += 1;
        }
    }
}

/// Writes each step of `level` whose pair has a bucket (`fill[p]`, its cursor) into `next`, in
/// order.
#[inline(never)]
fn scatter<S: Symbol>(seq: &[S], level: &[u32], fill: &mut [u32], next: &mut [u32]) {
    for &t in level {
        let p = seq[t as usize];
        if p != S::SEP {
            let f = &mut fill[p.index()];
            if *f != u32::MAX {
                next[*f as usize] = t;
                *f += 1;
            }
        }
    }
}

/// The learned structure: per state, the pairs that lead somewhere and where. State 0 is the
/// stationary start.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(super) struct Machine {
    /// `delta(s, p)` at `s P + p` (`NONE`: undefined).
    pub next: Vec<u32>,
    pub states: usize,
}

impl<'a> Tree<'a> {
    fn node(&mut self, total: u64) -> u32 {
        let id = u32::try_from(self.entries.len()).expect("fewer than 2^32 tree nodes");
        self.entries.push(Vec::new());
        self.total.push(total);
        self.parent.push(id);
        self.red.push(false);
        id
    }

    fn find(&mut self, mut n: u32) -> u32 {
        while self.parent[n as usize] != n {
            let p = self.parent[n as usize];
            self.parent[n as usize] = self.parent[p as usize];
            n = p;
        }
        n
    }

    /// The tree of windows of `seq` (pairs of `pairs`, each trace followed by [`Symbol::SEP`]).
    fn build<S: Symbol>(seq: &[S], pairs: &'a Pairs, s: MergeSettings) -> Tree<'a> {
        let mut tree = Tree {
            pairs,
            entries: Vec::new(),
            total: Vec::new(),
            parent: Vec::new(),
            red: Vec::new(),
            strata: Strata::new(pairs.actions(), pairs.inputs()),
        };
        // Per pair, its count at the current node and then its bucket's cursor; `seen` lists the
        // pairs set, so resetting costs what the node saw.
        let mut hist = vec![0u32; pairs.len()];
        let mut fill = vec![u32::MAX; pairs.len()];
        let mut seen: Vec<u32> = Vec::new();
        let mut level: Vec<u32> = (0..seq.len())
            .filter(|&t| seq[t] != S::SEP)
            .map(|t| t as u32)
            .collect();
        let root = tree.node(level.len() as u64);
        let mut nodes = vec![(root, 0usize, level.len())];
        let mut next = Vec::new();
        let mut next_nodes = Vec::new();
        for d in 0..s.depth {
            let expand = d + 1 < s.depth;
            next.clear();
            next_nodes.clear();
            for &(node, lo, hi) in &nodes {
                seen.clear();
                if hi - lo >= hist.len() {
                    // A node of more steps than pairs: count without noting first sightings (a
                    // branch on every step's count) and scan the histogram once.
                    count(&seq[d..], &level[lo..hi], &mut hist);
                    seen.extend((0..hist.len() as u32).filter(|&p| hist[p as usize] > 0));
                } else {
                    count_noting(&seq[d..], &level[lo..hi], &mut hist, &mut seen);
                    seen.sort_unstable();
                }
                let mut entries = Vec::with_capacity(seen.len());
                let mut cursor = next.len();
                for &p in &seen {
                    let p = p as usize;
                    let c = hist[p];
                    let child = if expand && c >= s.min_count {
                        let id = tree.node(u64::from(c));
                        fill[p] = cursor as u32;
                        next_nodes.push((id, cursor, cursor + c as usize));
                        cursor += c as usize;
                        id
                    } else {
                        NONE
                    };
                    entries.push(Entry {
                        pair: p as u32,
                        count: u64::from(c),
                        child,
                    });
                }
                next.resize(cursor, 0);
                scatter(&seq[d..], &level[lo..hi], &mut fill, &mut next);
                for &p in &seen {
                    hist[p as usize] = 0;
                    fill[p as usize] = u32::MAX;
                }
                tree.entries[node as usize] = entries;
            }
            std::mem::swap(&mut level, &mut next);
            std::mem::swap(&mut nodes, &mut next_nodes);
            if nodes.is_empty() {
                break;
            }
        }
        tree
    }

    /// Whether blue node `b` may be merged into red node `r` (see the module notes): `None` when
    /// not, else the evidence against it, `G + Q` (twice the log-likelihood the merge loses in the
    /// tested rows, plus the stratified shift), to choose among the compatible red nodes.
    ///
    /// `G` only grows along the walk and `Q >= 0`, so the walk stops as soon as `G` passes
    /// `bound` (the best score so far): that red node cannot win.
    fn compatible(&mut self, r: u32, b: u32, s: MergeSettings, bound: f64) -> Option<f64> {
        let (mut g, mut df) = (0.0, 0u64);
        self.strata.clear();
        let mut stack = vec![(r, b, 0usize)];
        let mut children = Vec::new();
        while let Some((a, bb, d)) = stack.pop() {
            let strata = &mut self.strata;
            let (ea, eb) = (&self.entries[a as usize], &self.entries[bb as usize]);
            common_inputs(self.pairs, ea, eb, |x, ra, rb| {
                let (gx, dfx) = g_test(ra, rb, s.min_count, s.symbol_count);
                g += gx;
                df += dfx;
                strata.add(x, ra, rb);
            });
            if g > bound {
                return None;
            }
            if d >= s.depth {
                continue;
            }
            children.clear();
            common_children(
                &self.entries[a as usize],
                &self.entries[bb as usize],
                &mut children,
            );
            for &(ca, cb) in &children {
                let (ca, cb) = (self.find(ca), self.find(cb));
                if ca != cb {
                    stack.push((ca, cb, d + 1));
                }
            }
        }
        if g > chi_square_quantile(df, s.alpha) {
            return None;
        }
        let (q, qdf) = self.strata.statistic();
        if q > chi_square_quantile(qdf, s.alpha) {
            return None;
        }
        Some(g + q)
    }

    /// Folds `b` into `r`; calls `blue(child, its count, the red node)` for every child a red node
    /// gains.
    fn fold(&mut self, r: u32, b: u32, mut blue: impl FnMut(u32, u64, u32)) {
        let mut stack = vec![(r, b)];
        while let Some((a, bb)) = stack.pop() {
            let (mut a, mut bb) = (self.find(a), self.find(bb));
            if a == bb {
                continue;
            }
            if self.red[bb as usize] && !self.red[a as usize] {
                std::mem::swap(&mut a, &mut bb);
            }
            self.parent[bb as usize] = a;
            self.total[a as usize] += self.total[bb as usize];
            let moved = std::mem::take(&mut self.entries[bb as usize]);
            let mut merged = Vec::with_capacity(moved.len() + self.entries[a as usize].len());
            let old = std::mem::take(&mut self.entries[a as usize]);
            let (mut i, mut j) = (0, 0);
            while i < old.len() || j < moved.len() {
                let take_old = j == moved.len() || (i < old.len() && old[i].pair < moved[j].pair);
                let take_new = i == old.len() || (j < moved.len() && moved[j].pair < old[i].pair);
                if take_old {
                    merged.push(old[i]);
                    i += 1;
                } else if take_new {
                    let e = moved[j];
                    if e.child != NONE && self.red[a as usize] {
                        let c = self.find(e.child);
                        blue(c, self.total[c as usize], a);
                    }
                    merged.push(e);
                    j += 1;
                } else {
                    let (mut e, f) = (old[i], moved[j]);
                    e.count += f.count;
                    match (e.child, f.child) {
                        (NONE, c) => {
                            e.child = c;
                            if c != NONE && self.red[a as usize] {
                                let c = self.find(c);
                                blue(c, self.total[c as usize], a);
                            }
                        }
                        (_, NONE) => {}
                        (c, f) => stack.push((c, f)),
                    }
                    merged.push(e);
                    i += 1;
                    j += 1;
                }
            }
            self.entries[a as usize] = merged;
        }
    }

    /// The red-blue loop.
    fn merge(&mut self, s: MergeSettings) -> Vec<u32> {
        let mut reds = vec![0u32];
        self.red[0] = true;
        // Blue candidates: (count, node, the red parent it was found under).
        let mut heap: BinaryHeap<(u64, Reverse<u32>, Reverse<u32>)> = BinaryHeap::new();
        for e in &self.entries[0] {
            if e.child != NONE {
                heap.push((self.total[e.child as usize], Reverse(e.child), Reverse(0)));
            }
        }
        while let Some((total, Reverse(b), Reverse(parent))) = heap.pop() {
            if self.find(b) != b || self.red[b as usize] {
                continue;
            }
            if self.total[b as usize] != total {
                heap.push((self.total[b as usize], Reverse(b), Reverse(parent)));
                continue;
            }
            // The compatible red node with the least evidence against the merge; on ties the
            // red parent (a step that shows nothing keeps the state: modes persist), then the
            // first red. Not simply the first compatible one: with little evidence everything
            // is compatible, and the start state would swallow every rare node, forgetting what
            // the machine knew.
            let parent = self.find(parent);
            let mut into: Option<(f64, u32)> = None;
            let order = std::iter::once(parent).chain(reds.iter().copied());
            for r in order.collect::<Vec<_>>() {
                let r = self.find(r);
                let bound = into.map_or(f64::INFINITY, |(best, _)| best);
                if let Some(score) = self.compatible(r, b, s, bound)
                    && score < bound
                {
                    into = Some((score, r));
                }
            }
            match into {
                Some((_, r)) => {
                    let mut gained = Vec::new();
                    self.fold(r, b, |c, t, p| gained.push((t, Reverse(c), Reverse(p))));
                    heap.extend(gained);
                }
                None => {
                    self.red[b as usize] = true;
                    reds.push(b);
                    for e in &self.entries[b as usize] {
                        if e.child != NONE {
                            heap.push((self.total[e.child as usize], Reverse(e.child), Reverse(b)));
                        }
                    }
                }
            }
        }
        let mut out = Vec::with_capacity(reds.len());
        for r in reds {
            let r = self.find(r);
            if !out.contains(&r) {
                out.push(r);
            }
        }
        out
    }
}

/// A row's entries one input at a time, ascending by input (pairs are sorted by input first).
fn by_input<'e>(
    pairs: &'e Pairs,
    entries: &'e [Entry],
) -> impl Iterator<Item = (usize, &'e [Entry])> {
    let mut rest = entries;
    std::iter::from_fn(move || {
        let x = pairs.input(rest.first()?.pair as usize);
        let n = rest
            .iter()
            .position(|e| pairs.input(e.pair as usize) != x)
            .unwrap_or(rest.len());
        let (group, tail) = rest.split_at(n);
        rest = tail;
        Some((x, group))
    })
}

/// The action counts of one input's entries.
fn action_row(pairs: &Pairs, group: &[Entry]) -> [u64; MAX_ACTIONS] {
    let mut row = [0; MAX_ACTIONS];
    for e in group {
        row[pairs.action(e.pair as usize).index()] = e.count;
    }
    row
}

/// Calls `f(input, a's action counts, b's)` (`|Y|` each) for every input both rows have,
/// ascending by input.
fn common_inputs(
    pairs: &Pairs,
    a: &[Entry],
    b: &[Entry],
    mut f: impl FnMut(usize, &[u64], &[u64]),
) {
    let ny = pairs.actions();
    let (mut ga, mut gb) = (by_input(pairs, a).peekable(), by_input(pairs, b).peekable());
    while let (Some(&(xa, ea)), Some(&(xb, eb))) = (ga.peek(), gb.peek()) {
        match xa.cmp(&xb) {
            std::cmp::Ordering::Less => {
                ga.next();
            }
            std::cmp::Ordering::Greater => {
                gb.next();
            }
            std::cmp::Ordering::Equal => {
                let (ra, rb) = (action_row(pairs, ea), action_row(pairs, eb));
                f(xa, &ra[..ny], &rb[..ny]);
                ga.next();
                gb.next();
            }
        }
    }
}

/// The children both rows have, pair by pair.
fn common_children(a: &[Entry], b: &[Entry], out: &mut Vec<(u32, u32)>) {
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].pair.cmp(&b[j].pair) {
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
            std::cmp::Ordering::Equal => {
                if a[i].child != NONE && b[j].child != NONE {
                    out.push((a[i].child, b[j].child));
                }
                i += 1;
                j += 1;
            }
        }
    }
}

/// The G statistic `2 sum c ln(c / expected)` of the 2 x K table of two action rows, and its
/// degrees of freedom `K - 1`, after pooling the actions seen fewer than `symbol_count` times in
/// both rows together into one bin. Rows of fewer than `min_count` observations on either side
/// are not tested: `(0, 0)`.
pub(super) fn g_test(a: &[u64], b: &[u64], min_count: u32, symbol_count: u32) -> (f64, u64) {
    let (na, nb): (u64, u64) = (a.iter().sum(), b.iter().sum());
    if na < u64::from(min_count) || nb < u64::from(min_count) {
        return (0.0, 0);
    }
    let mut bins: Vec<(u64, u64)> = Vec::with_capacity(a.len() + 1);
    let mut pooled = (0u64, 0u64);
    for y in 0..a.len() {
        if a[y] + b[y] == 0 {
            continue;
        }
        if a[y] + b[y] < u64::from(symbol_count) {
            pooled.0 += a[y];
            pooled.1 += b[y];
        } else {
            bins.push((a[y], b[y]));
        }
    }
    if pooled.0 + pooled.1 > 0 {
        bins.push(pooled);
    }
    if bins.len() < 2 {
        return (0.0, 0);
    }
    let n = (na + nb) as f64;
    let (na, nb) = (na as f64, nb as f64);
    let term = |c: u64, side: f64, col: f64| {
        if c == 0 {
            0.0
        } else {
            let c = c as f64;
            c * (c * n / (side * col)).ln()
        }
    };
    let g: f64 = bins
        .iter()
        .map(|&(ca, cb)| {
            let col = (ca + cb) as f64;
            term(ca, na, col) + term(cb, nb, col)
        })
        .sum();
    (2.0 * g, bins.len() as u64 - 1)
}

/// The generalised Cochran-Mantel-Haenszel statistic of one input over many 2 x 5 tables (strata,
/// here the row pairs of the walk): the b side's counts minus their expectation under "same
/// distribution in this stratum", summed over strata, against the summed hypergeometric covariance.
/// It adds up a *consistent* shift seen a few times in each of many strata (a hidden mode shows in
/// many rows of one or two observations), which no per-row test can see, and it compares like with
/// like: a stratum weighs nothing unless both sides have it.
#[derive(Debug, Clone, Copy)]
pub(super) struct Stratified {
    /// `|Y|`: only the first `actions` entries are used.
    actions: usize,
    dev: [f64; MAX_ACTIONS],
    cov: [[f64; MAX_ACTIONS]; MAX_ACTIONS],
}

impl Stratified {
    pub(super) fn new(actions: usize) -> Stratified {
        Stratified {
            actions,
            dev: [0.0; MAX_ACTIONS],
            cov: [[0.0; MAX_ACTIONS]; MAX_ACTIONS],
        }
    }

    fn clear(&mut self) {
        let k = self.actions;
        self.dev[..k].fill(0.0);
        for row in &mut self.cov[..k] {
            row[..k].fill(0.0);
        }
    }

    /// Adds one stratum: the two sides' counts per action (`|Y|` each).
    pub(super) fn add(&mut self, a: &[u64], b: &[u64]) {
        let k = self.actions;
        let (na, nb): (u64, u64) = (a[..k].iter().sum(), b[..k].iter().sum());
        let n = na + nb;
        if na == 0 || nb == 0 || n < 2 {
            return;
        }
        let (nf, na, nb) = (n as f64, na as f64, nb as f64);
        let mut m = [0.0; MAX_ACTIONS];
        for (y, m) in m[..k].iter_mut().enumerate() {
            *m = (a[y] + b[y]) as f64;
        }
        let f = na * nb / (nf * nf * (nf - 1.0));
        for y in 0..k {
            if m[y] == 0.0 {
                continue;
            }
            self.dev[y] += b[y] as f64 - nb * m[y] / nf;
            for z in 0..k {
                let diag = if y == z { nf * m[y] } else { 0.0 };
                self.cov[y][z] += f * (diag - m[y] * m[z]);
            }
        }
    }

    /// `dev' cov^- dev` and its degrees of freedom (the rank of `cov`), by symmetric elimination
    /// that skips the directions of no variance (the counts sum to their totals, so one always has
    /// none).
    pub(super) fn statistic(&self) -> (f64, u64) {
        let k = self.actions;
        let (mut s, mut m) = (self.dev, self.cov);
        let scale = (0..k).map(|y| m[y][y]).fold(0.0, f64::max);
        if scale <= 0.0 {
            return (0.0, 0);
        }
        let (mut q, mut df) = (0.0, 0);
        for i in 0..k {
            let p = m[i][i];
            if p <= 1e-9 * scale {
                continue;
            }
            q += s[i] * s[i] / p;
            df += 1;
            let pivot_row = m[i];
            for j in i + 1..k {
                let f = m[j][i] / p;
                s[j] -= f * s[i];
                for (mjl, &mil) in m[j][..k].iter_mut().zip(&pivot_row[..k]).skip(i + 1) {
                    *mjl -= f * mil;
                }
            }
        }
        (q, df)
    }
}

/// The stratified statistics of one walk, one per input met, summed in input order; the
/// accumulators are reused from walk to walk, so a walk costs what it meets, not `|X|`.
struct Strata {
    actions: usize,
    /// Per input, its accumulator in `pool` ([`NONE`]: not met in this walk).
    slot: Vec<u32>,
    /// The inputs met, in the order met.
    met: Vec<u32>,
    pool: Vec<Stratified>,
}

impl Strata {
    fn new(actions: usize, inputs: usize) -> Strata {
        Strata {
            actions,
            slot: vec![NONE; inputs],
            met: Vec::new(),
            pool: Vec::new(),
        }
    }

    fn clear(&mut self) {
        for &x in &self.met {
            self.slot[x as usize] = NONE;
        }
        self.met.clear();
    }

    fn add(&mut self, x: usize, a: &[u64], b: &[u64]) {
        if self.slot[x] == NONE {
            let k = self.met.len();
            if k == self.pool.len() {
                self.pool.push(Stratified::new(self.actions));
            } else {
                self.pool[k].clear();
            }
            self.slot[x] = k as u32;
            self.met.push(x as u32);
        }
        self.pool[self.slot[x] as usize].add(a, b);
    }

    /// The summed statistic and degrees of freedom, inputs ascending (an input not met adds
    /// nothing).
    fn statistic(&mut self) -> (f64, u64) {
        self.met.sort_unstable();
        self.met.iter().fold((0.0, 0), |(q, df), &x| {
            let (qx, dfx) = self.pool[self.slot[x as usize] as usize].statistic();
            (q + qx, df + dfx)
        })
    }
}

/// The standard normal quantile `z` with `P(Z > z) = p`, `0 < p <= 0.5` (Abramowitz and Stegun
/// 26.2.23, absolute error below 4.5e-4).
pub(super) fn normal_upper_quantile(p: f64) -> f64 {
    let t = (-2.0 * p.ln()).sqrt();
    t - (2.515517 + 0.802853 * t + 0.010328 * t * t)
        / (1.0 + 1.432788 * t + 0.189269 * t * t + 0.001308 * t * t * t)
}

/// The chi-square quantile of `df` degrees of freedom at upper tail `alpha` (Wilson and Hilferty's
/// cube-root normal approximation); 0 degrees of freedom give 0 (nothing to test, always passes).
pub(super) fn chi_square_quantile(df: u64, alpha: f64) -> f64 {
    if df == 0 {
        return 0.0;
    }
    let k = df as f64;
    let h = 2.0 / (9.0 * k);
    let z = normal_upper_quantile(alpha);
    k * (1.0 - h + z * h.sqrt()).powi(3).max(0.0)
}

/// The merged machine of the windows of `seq` (pairs of `pairs`, each trace followed by
/// [`Symbol::SEP`]).
pub(super) fn learn<S: Symbol>(seq: &[S], pairs: &Pairs, s: MergeSettings) -> Machine {
    let mut tree = Tree::build(seq, pairs, s);
    let reds = tree.merge(s);
    let mut index = vec![NONE; tree.entries.len()];
    for (i, &r) in reds.iter().enumerate() {
        index[r as usize] = i as u32;
    }
    let np = pairs.len();
    let mut next = vec![NONE; reds.len() * np];
    for (i, &r) in reds.iter().enumerate() {
        for k in 0..tree.entries[r as usize].len() {
            let e = tree.entries[r as usize][k];
            if e.child != NONE {
                let c = tree.find(e.child);
                next[i * np + e.pair as usize] = index[c as usize];
            }
        }
    }
    Machine {
        next,
        states: reds.len(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) {
        assert!((a - b).abs() < tol, "{a} != {b}");
    }

    proptest::proptest! {
        #[test]
        fn both_counts_give_the_same_histogram_and_pairs(
            seq in proptest::collection::vec(0u8..12, 1..200),
            picks in proptest::collection::vec(0usize..200, 0..100),
        ) {
            // Pair 11 plays the break.
            let seq: Vec<u8> = seq.iter().map(|&p| if p == 11 { u8::SEP } else { p }).collect();
            let mut level: Vec<u32> = picks.iter().map(|&t| (t % seq.len()) as u32).collect();
            level.sort_unstable();
            let (mut a, mut b) = (vec![0u32; 11], vec![0u32; 11]);
            count(&seq, &level, &mut a);
            let mut seen = Vec::new();
            count_noting(&seq, &level, &mut b, &mut seen);
            seen.sort_unstable();
            proptest::prop_assert_eq!(&a, &b);
            let nonzero: Vec<u32> = (0..11).filter(|&p| a[p as usize] > 0).collect();
            proptest::prop_assert_eq!(seen, nonzero);
            let total: u32 = a.iter().sum();
            let expected = level.iter().filter(|&&t| seq[t as usize] != u8::SEP).count();
            proptest::prop_assert_eq!(total as usize, expected);
        }
    }

    #[test]
    fn g_test_by_hand() {
        // 2 x 2 table (6, 2) vs (2, 6): n = 16, each expected cell 4:
        // G = 2 (6 ln(6/4) + 2 ln(2/4)) * 2 = 4 (6 ln 1.5 - 2 ln 2).
        let (g, df) = g_test(&[6, 2, 0, 0, 0], &[2, 6, 0, 0, 0], 1, 1);
        close(g, 4.0 * (6.0 * 1.5f64.ln() - 2.0 * 2f64.ln()), 1e-12);
        assert_eq!(df, 1);
        // Identical rows: G = 0, df = 2.
        assert_eq!(g_test(&[3, 3, 3, 0, 0], &[3, 3, 3, 0, 0], 1, 1), (0.0, 2));
        // Below min_count on one side: not tested.
        assert_eq!(g_test(&[6, 2, 0, 0, 0], &[1, 0, 0, 0, 0], 2, 1), (0.0, 0));
        // Pooling: actions 2 and 3 (1 + 1 and 0 + 1 < 3) make one bin (1, 2):
        // a = [5, 0, 1, 0, 0], b = [0, 5, 1, 1, 0]:
        // bins (5, 0), (0, 5), pooled (1, 2): n = 13, na = 6, nb = 7.
        let (g, df) = g_test(&[5, 0, 1, 0, 0], &[0, 5, 1, 1, 0], 1, 3);
        let (n, na, nb) = (13.0f64, 6.0f64, 7.0f64);
        let expected = 2.0
            * (5.0 * (5.0 * n / (na * 5.0)).ln()
                + 5.0 * (5.0 * n / (nb * 5.0)).ln()
                + 1.0 * (1.0 * n / (na * 3.0)).ln()
                + 2.0 * (2.0 * n / (nb * 3.0)).ln());
        close(g, expected, 1e-12);
        assert_eq!(df, 2);
        // Everything in one bin: nothing to test.
        assert_eq!(g_test(&[4, 0, 0, 0, 0], &[9, 0, 0, 0, 0], 1, 1), (0.0, 0));
    }

    #[test]
    fn cochran_mantel_haenszel_by_hand() {
        // One 2 x 2 stratum a = (6, 2), b = (2, 6): n = 16, m = (8, 8). The b side's `up` count
        // 2 against its expectation 8 * 8 / 16 = 4, variance 8 * 8 * 8 * 8 / (16^2 * 15):
        // Q = 4 / (4096 / 3840) = 3.75 on 1 degree of freedom.
        let mut c = Stratified::new(5);
        c.add(&[6, 2, 0, 0, 0], &[2, 6, 0, 0, 0]);
        let (q, df) = c.statistic();
        close(q, 3.75, 1e-12);
        assert_eq!(df, 1);
        // Strata of one observation per side add up: 20 strata a = (1, 1) [for its 1/2 share
        // of up], b = (1, 0). Each: n = 3, m = (2, 1), deviation 1 - 2/3 = 1/3, variance
        // 2 * 1 / (9 * 2) * (3 * 2 - 4) = 2/9. Q = (20/3)^2 / (40/9) = 10.
        let mut c = Stratified::new(5);
        for _ in 0..20 {
            c.add(&[1, 1, 0, 0, 0], &[1, 0, 0, 0, 0]);
        }
        let (q, df) = c.statistic();
        close(q, 10.0, 1e-9);
        assert_eq!(df, 1);
        // A side alone, or one action only: no information.
        let mut c = Stratified::new(5);
        c.add(&[3, 0, 0, 0, 0], &[0, 0, 0, 0, 0]);
        c.add(&[3, 0, 0, 0, 0], &[2, 0, 0, 0, 0]);
        assert_eq!(c.statistic(), (0.0, 0));
    }

    #[test]
    fn quantiles_are_near_the_tables() {
        close(normal_upper_quantile(0.05), 1.6449, 1e-3);
        close(normal_upper_quantile(0.001), 3.0902, 1e-3);
        // Tables: chi2(1) 0.05 = 3.841, chi2(4) 0.05 = 9.488, chi2(10) 0.001 = 29.588,
        // chi2(50) 0.001 = 86.661; Wilson-Hilferty is within 3% (worst at 1 df).
        close(chi_square_quantile(1, 0.05) / 3.841, 1.0, 0.03);
        close(chi_square_quantile(4, 0.05) / 9.488, 1.0, 0.01);
        close(chi_square_quantile(10, 0.001) / 29.588, 1.0, 0.01);
        close(chi_square_quantile(50, 0.001) / 86.661, 1.0, 0.005);
        assert_eq!(chi_square_quantile(0, 0.01), 0.0);
    }

    /// The thesis's 80 pairs: pair `p` is code `5 x + y`.
    fn grid() -> Pairs {
        Pairs::from_codes(&crate::world::Schema::bits4(), 0..80)
    }

    fn settings(depth: usize) -> MergeSettings {
        MergeSettings {
            depth,
            min_count: 1,
            symbol_count: 1,
            alpha: 0.001,
        }
    }

    #[test]
    fn tree_counts_windows_by_hand() {
        // One trace of pairs 1 2 1 2 1, depth 2: windows (1 2) (2 1) (1 2) (2 1) (1).
        let seq = [1u8, 2, 1, 2, 1, u8::SEP];
        let pairs = grid();
        let tree = Tree::build(&seq, &pairs, settings(2));
        let root = &tree.entries[0];
        assert_eq!(root.len(), 2);
        assert_eq!((root[0].pair, root[0].count), (1, 3));
        assert_eq!((root[1].pair, root[1].count), (2, 2));
        // After 1: then 2 twice (the last window ends at the trace's end).
        let after1 = &tree.entries[root[0].child as usize];
        assert_eq!(after1.len(), 1);
        assert_eq!((after1[0].pair, after1[0].count), (2, 2));
        assert_eq!(after1[0].child, NONE, "depth 2 stops here");
        assert_eq!(tree.total[root[0].child as usize], 3);
        // Two traces: no window crosses the separator.
        let tree = Tree::build(&[1u16, u16::SEP, 2, u16::SEP], &pairs, settings(3));
        assert_eq!(tree.total[0], 2);
        assert!(tree.entries[1].is_empty() && tree.entries[2].is_empty());
    }

    #[test]
    fn a_periodic_sequence_folds_into_its_cycle() {
        // 1 2 3 1 2 3 ...: three states, each pair leading to the next one.
        let seq: Vec<u32> = (0..300).map(|i| i % 3 + 1).chain([u32::SEP]).collect();
        let pairs = grid();
        let m = learn(&seq, &pairs, settings(6));
        let next = |s: u32, p: usize| m.next[s as usize * 80 + p];
        // The start, then the states after 1, after 2 and after 3.
        assert_eq!(
            m.states,
            4,
            "{:?}",
            (0..m.states)
                .map(|s| (1..4).map(|p| next(s as u32, p)).collect::<Vec<_>>())
                .collect::<Vec<_>>()
        );
        let s1 = next(0, 1);
        let s2 = next(s1, 2);
        let s3 = next(s2, 3);
        assert_eq!(next(s3, 1), s1);
        assert_eq!(next(s1, 1), NONE, "1 never follows 1");
    }

    #[test]
    fn every_symbol_width_learns_the_same_machine() {
        // A sequence with breaks and a few dozen pairs, from a fixed linear congruence.
        let mut v = 7u32;
        let codes: Vec<u32> = (0..3000)
            .map(|_| {
                v = v.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                v >> 16 & 31
            })
            .collect();
        let breaking = |sep: u32| -> Vec<u32> {
            codes
                .iter()
                .enumerate()
                .map(|(t, &c)| if t % 700 == 699 { sep } else { c })
                .chain([sep])
                .collect()
        };
        let pairs = grid();
        let wide = learn(&breaking(u32::SEP), &pairs, settings(5));
        let seq16: Vec<u16> = breaking(u16::SEP.into())
            .iter()
            .map(|&c| c as u16)
            .collect();
        let seq8: Vec<u8> = breaking(u8::SEP.into()).iter().map(|&c| c as u8).collect();
        for m in [
            learn(&seq16, &pairs, settings(5)),
            learn(&seq8, &pairs, settings(5)),
        ] {
            assert_eq!((m.states, &m.next), (wide.states, &wide.next));
        }
        assert!(wide.states > 1);
    }
}
