//! How much each sub-shape leans on each of its parents when it backs off: weights learned by
//! held-out likelihood over the lattice (deleted interpolation, Jelinek and Mercer 1980, on the
//! lattice of sub-shapes instead of one chain).
//!
//! A context of sub-shape `A` backs off to `L_A = sum_f w_{A,f} P_{A - {f}}`, a mixture of its
//! parents, each dropping one feature. Which feature is harmless to drop depends on the behaviour:
//! for Crash dropping `y_{t-1}` is fatal and dropping `x_{t-1}` harmless, and for Spiral the
//! current perception and heading must stay while a run length or an older perception may go. The uniform
//! mean (every `w = 1/|A|`) pays for the bad parents at every level of the lattice, and a new map
//! meets many contexts the training never saw: on Spiral's Testing Group 2 traces it cost 0.43 nats
//! per step against the transducer's chain at 0.08. So the weights are fitted the way the shape is
//! chosen, by the held-out likelihood of the training maps: each fold is predicted by the other
//! folds' counts, bottom-up over the lattice (a sub-shape's held-out distribution needs its
//! parents'), and each sub-shape's weights are the maximum a posteriori mixture weights of its
//! held-out steps (expectation-maximisation, Dirichlet pseudo-count [`PRIOR`] per parent), the
//! Witten-Bell mass of the counts fixed.

use super::{Columns, Contexts, Feature, MAX_FEATURES, NO_ID, Row, Space, shifts, witten_bell};
use crate::agents::uniform_dist;
use crate::learn::automata::counts::FxHashMap;
use crate::world::MAX_ACTIONS;

/// Each sub-shape's weights on its parents.
#[derive(Debug, Clone, PartialEq)]
pub struct Backoff {
    /// The shape's length `m`.
    m: usize,
    /// `weights[a * m + i]`: sub-shape `a`'s weight on its parent without shape position `i`
    /// (zero when `i` is not in `a`); each non-empty `a`'s weights sum to 1.
    weights: Vec<f64>,
}

/// The most steps whose held-out predictions the weights are fitted to, evenly spaced (the counts
/// that predict them are every step's).
const MAX_FIT_STEPS: usize = 1 << 13;
/// The most step contexts (4 bytes each) [`learn`] keeps for the sub-shapes still to refine.
const MAX_KEPT_IDS: usize = 1 << 24;
/// Dirichlet pseudo-count per parent: a sub-shape leaves the mean only on the evidence of a few
/// dozen held-out steps that back off to it. The held-out maps are six training maps, unlike the
/// random maps of the tests, so the weights should not follow a handful of their steps: measured
/// on the default reproduction, 1, 10, 30 and 300 give the same segmentation gain up to 30 (frame
/// accuracy 0.896-0.897 against 0.876 at 300 and 0.860 with the mean), and ZigZag's Group 2
/// recognition 87%, 89%, 90% and 92% (92% with the mean; 100 traces, so within two standard
/// errors). Chosen on that reproduction: a tuned constant, stated as such in the docs.
pub const PRIOR: f64 = 30.0;
const EM_ROUNDS: usize = 200;
const EM_TOLERANCE: f64 = 1e-7;
/// How far a stored node's weights may sum from 1.
const SUM_TOLERANCE: f64 = 1e-6;

impl Backoff {
    /// Every parent alike: the mean (what models before learned weights used). `m` is a shape's
    /// length, at most [`MAX_FEATURES`].
    pub fn uniform(m: usize) -> Backoff {
        let mut weights = vec![0.0; (1 << m) * m];
        for a in 1..1usize << m {
            let share = 1.0 / f64::from(a.count_ones());
            for i in members(a, m) {
                weights[a * m + i] = share;
            }
        }
        Backoff { m, weights }
    }

    /// Weights read back (a model file's), checked: `2^m` nodes of `m` each, non-negative, zero
    /// off the node's positions, summing to 1 on every non-empty node.
    pub fn from_values(m: usize, weights: Vec<f64>) -> std::result::Result<Backoff, String> {
        if m > usize::from(MAX_FEATURES) {
            return Err(format!(
                "backoff: a shape of {m} features, at most {MAX_FEATURES}"
            ));
        }
        let subsets = 1usize << m;
        if weights.len() != subsets * m {
            return Err(format!(
                "backoff: expected {} weights ({subsets} sub-shapes of {m} positions), got {}",
                subsets * m,
                weights.len()
            ));
        }
        for a in 0..subsets {
            let node = &weights[a * m..][..m];
            if node.iter().any(|w| !w.is_finite() || *w < 0.0) {
                return Err(format!(
                    "backoff: sub-shape {a} has a weight that is negative or not finite"
                ));
            }
            if (0..m).any(|i| a >> i & 1 == 0 && node[i] != 0.0) {
                return Err(format!(
                    "backoff: sub-shape {a} weighs a parent it does not have"
                ));
            }
            let sum: f64 = node.iter().sum();
            if a > 0 && (sum - 1.0).abs() > SUM_TOLERANCE {
                return Err(format!(
                    "backoff: sub-shape {a}'s weights sum to {sum}, expected 1"
                ));
            }
        }
        Ok(Backoff { m, weights })
    }

    /// The shape's length.
    pub fn len(&self) -> usize {
        self.m
    }

    /// Whether the shape is empty (no sub-shape backs off to a parent).
    pub fn is_empty(&self) -> bool {
        self.m == 0
    }

    /// Sub-shape `a`'s weight on its parent without each shape position.
    #[inline]
    pub fn of(&self, a: usize) -> &[f64] {
        &self.weights[a * self.m..][..self.m]
    }

    /// Every weight, sub-shape-major (a model file's `backoff`).
    pub fn values(&self) -> &[f64] {
        &self.weights
    }
}

/// The shape positions in sub-shape `a`.
fn members(a: usize, m: usize) -> impl Iterator<Item = usize> {
    (0..m).filter(move |i| a >> i & 1 == 1)
}

/// The weights of the shape made of the candidates `subset` (in shape order), fitted on `cols`'s
/// folds; the mean when there are fewer than two folds or two features.
pub(super) fn learn(
    cols: &Columns,
    subset: &[usize],
    features: &[Feature],
    space: Space,
) -> Backoff {
    learn_keeping(cols, subset, features, space, MAX_KEPT_IDS)
}

/// [`learn`], keeping at most `max_kept` step contexts between sub-shapes.
pub(super) fn learn_keeping(
    cols: &Columns,
    subset: &[usize],
    features: &[Feature],
    space: Space,
    max_kept: usize,
) -> Backoff {
    let m = subset.len();
    let shape: Vec<Feature> = subset.iter().map(|&c| features[c]).collect();
    let (true, Ok(_)) = (m >= 2 && cols.fold_count >= 2, shifts(&shape, space)) else {
        return Backoff::uniform(m);
    };
    let n = cols.n;
    let fitted = n.min(MAX_FIT_STEPS);
    let steps: Vec<usize> = (0..fitted).map(|j| j * n / fitted).collect();
    let mut backoff = Backoff::uniform(m);
    let mut nodes: Vec<Node> = Vec::with_capacity(1 << m);
    // Each sub-shape's context of every step (numbered in order of first appearance): its
    // parent's without its last position, refined by that position's value. A parent's are kept
    // until its last such child (the one adding position `m - 1`), within a budget past which
    // they are refined again from the empty shape's (the numbering is the same either way).
    let mut kept: Vec<Option<Contexts>> = (0..1usize << m).map(|_| None).collect();
    let mut budget = max_kept / n.max(1);
    let mut table = Vec::new();
    for a in 0..1usize << m {
        let last = (0..m).rev().find(|&i| a >> i & 1 == 1);
        let here = match last {
            None => Contexts::root(n),
            Some(i) => {
                let refine = |c: &Contexts, j: usize, table: &mut Vec<u32>| {
                    c.refine(cols.column(subset[j]), shape[j].radix(space), table)
                };
                let parent = a & !(1 << i);
                let rebuilt;
                let from = match &kept[parent] {
                    Some(c) => c,
                    None => {
                        rebuilt = members(parent, m)
                            .fold(Contexts::root(n), |c, j| refine(&c, j, &mut table));
                        &rebuilt
                    }
                };
                let here = refine(from, i, &mut table);
                if i == m - 1 && kept[parent].take().is_some() {
                    budget += 1;
                }
                here
            }
        };
        let mut node = Node::count(cols, &here, &steps);
        if last.is_none_or(|i| i < m - 1) && budget > 0 {
            kept[a] = Some(here);
            budget -= 1;
        }
        let parents: Vec<&Node> = members(a, m).map(|i| &nodes[a & !(1 << i)]).collect();
        if parents.len() >= 2 {
            fit_node(&mut backoff, a, &node, &parents, cols, &steps);
        }
        let weights: Vec<f64> = members(a, m).map(|i| backoff.of(a)[i]).collect();
        node.predict(cols.ny, &parents, &weights);
        nodes.push(node);
    }
    backoff
}

/// One sub-shape's held-out view of the fitted steps. A fitted step's prediction depends only on
/// its context and its fold (the other folds' counts), so steps are grouped into those pairs.
struct Node {
    /// Per fitted step, its (context, fold) pair.
    pair_of_step: Vec<u32>,
    /// Per pair: the counts of its context over the other folds' steps, and a fitted step of it.
    rest: Vec<Row>,
    first_step: Vec<u32>,
    /// Per pair: the held-out distribution, `|Y|` entries.
    held: Vec<f64>,
}

impl Node {
    /// The node of the sub-shape whose contexts are `contexts`: the fitted steps' pairs, in
    /// order of first appearance, and each pair's counts.
    fn count(cols: &Columns, contexts: &Contexts, steps: &[usize]) -> Node {
        let (ny, folds) = (cols.ny, cols.fold_count);
        // The contexts of the fitted steps, numbered in order of first appearance among them (the
        // others are not counted), and their pairs.
        let mut fitted = vec![NO_ID; contexts.count];
        let mut pair_at: Vec<u32> = Vec::new();
        let mut pairs: Vec<(u32, u8)> = Vec::new();
        let mut first_step = Vec::new();
        let pair_of_step: Vec<u32> = steps
            .iter()
            .enumerate()
            .map(|(j, &t)| {
                let c = &mut fitted[contexts.ids[t] as usize];
                if *c == NO_ID {
                    *c = (pair_at.len() / folds) as u32;
                    pair_at.resize(pair_at.len() + folds, NO_ID);
                }
                let (c, fold) = (*c, cols.folds[t]);
                let p = &mut pair_at[c as usize * folds + usize::from(fold)];
                if *p == NO_ID {
                    *p = pairs.len() as u32;
                    pairs.push((c, fold));
                    first_step.push(j as u32);
                }
                *p
            })
            .collect();
        let mut per_fold = vec![0u64; pair_at.len() * ny];
        for (t, &id) in contexts.ids.iter().enumerate() {
            let c = fitted[id as usize];
            if c != NO_ID {
                let at = (c as usize * folds + usize::from(cols.folds[t])) * ny;
                per_fold[at + usize::from(cols.actions[t])] += 1;
            }
        }
        let mut rest = vec![[0u64; MAX_ACTIONS]; pairs.len()];
        for (p, &(c, own)) in pairs.iter().enumerate() {
            let row = &mut rest[p];
            for fold in (0..folds).filter(|&f| f != usize::from(own)) {
                let counts = &per_fold[(c as usize * folds + fold) * ny..][..ny];
                for (r, &n) in row.iter_mut().zip(counts) {
                    *r += n;
                }
            }
        }
        Node {
            pair_of_step,
            rest,
            first_step,
            held: Vec::new(),
        }
    }

    /// The parents' pairs of pair `p` (the same steps, each in its parent's context).
    fn parent_pair(&self, parent: &Node, p: usize) -> usize {
        parent.pair_of_step[self.first_step[p] as usize] as usize
    }

    /// Each pair's held-out distribution: Witten-Bell over the other folds' counts, backing off
    /// to the parents' held-out distributions mixed by `weights`, one per parent (the uniform for
    /// the root).
    fn predict(&mut self, ny: usize, parents: &[&Node], weights: &[f64]) {
        let uniform = uniform_dist(ny);
        let mut lower = [0.0; MAX_ACTIONS];
        self.held = vec![0.0; self.rest.len() * ny];
        for p in 0..self.rest.len() {
            if parents.is_empty() {
                lower = uniform;
            } else {
                lower[..ny].fill(0.0);
                for (parent, &w) in parents.iter().zip(weights) {
                    let q = &parent.held[self.parent_pair(parent, p) * ny..][..ny];
                    for (l, &q) in lower[..ny].iter_mut().zip(q) {
                        *l += w * q;
                    }
                }
            }
            witten_bell(
                &self.rest[p][..ny],
                &lower[..ny],
                &mut self.held[p * ny..][..ny],
            );
        }
    }
}

/// Sub-shape `a`'s weights: the MAP mixture weights of its parents' held-out probabilities of the
/// fitted steps' actions, each step's Witten-Bell mass on its own counts held fixed. Steps of the
/// same pair and action count once, with their number.
fn fit_node(
    backoff: &mut Backoff,
    a: usize,
    node: &Node,
    parents: &[&Node],
    cols: &Columns,
    steps: &[usize],
) {
    let (m, ny, k) = (backoff.m, cols.ny, parents.len());
    let mut events: FxHashMap<(u32, u8), f64> = FxHashMap::default();
    for (&p, &t) in node.pair_of_step.iter().zip(steps) {
        *events.entry((p, cols.actions[t])).or_insert(0.0) += 1.0;
    }
    let mut events: Vec<((u32, u8), f64)> = events.into_iter().collect();
    events.sort_unstable_by_key(|e| e.0);
    // Per event: its number of steps, the counts' own probability of the action, the back-off's
    // mass, and each parent's held-out probability of the action.
    let mut number = Vec::with_capacity(events.len());
    let mut own = Vec::with_capacity(events.len());
    let mut mass = Vec::with_capacity(events.len());
    let mut q = Vec::with_capacity(events.len() * k);
    for &((p, y), count) in &events {
        let (p, y) = (p as usize, usize::from(y));
        let r = &node.rest[p];
        let total: u64 = r[..ny].iter().sum();
        let distinct = r[..ny].iter().filter(|&&c| c > 0).count() as f64;
        let (o, b) = if total == 0 {
            (0.0, 1.0)
        } else {
            let denom = total as f64 + distinct;
            (r[y] as f64 / denom, distinct / denom)
        };
        number.push(count);
        own.push(o);
        mass.push(b);
        q.extend(
            parents
                .iter()
                .map(|parent| parent.held[node.parent_pair(parent, p) * ny + y]),
        );
    }
    let mut w = vec![1.0 / k as f64; k];
    let mut acc = vec![0.0; k];
    for _ in 0..EM_ROUNDS {
        acc.fill(0.0);
        for (((&c, &o), &b), qj) in number.iter().zip(&own).zip(&mass).zip(q.chunks_exact(k)) {
            let mix: f64 = w.iter().zip(qj).map(|(w, q)| w * q).sum();
            // Every parent's probability is positive and `b > 0`, so the total is too.
            let scale = c * b / (o + b * mix);
            for ((a, &w), &q) in acc.iter_mut().zip(&w).zip(qj) {
                *a += scale * w * q;
            }
        }
        let total: f64 = acc.iter().sum::<f64>() + PRIOR * k as f64;
        let mut change = 0.0f64;
        for (w, &a) in w.iter_mut().zip(&acc) {
            let next = (a + PRIOR) / total;
            change = change.max((next - *w).abs());
            *w = next;
        }
        if change < EM_TOLERANCE {
            break;
        }
    }
    for (i, wi) in members(a, m).zip(w) {
        backoff.weights[a * m + i] = wi;
    }
}
