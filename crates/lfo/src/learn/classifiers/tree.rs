//! `dt`: a decision tree grown as KNIME's Decision Tree Learner grows it (thesis ref. [20], SPRINT):
//! binary splits `feature <= threshold` chosen by the Gini index, at least `min_records` training
//! rows in each child (KNIME's "min number records per node", default 2), no pruning.
//!
//! Candidate thresholds are the midpoints between consecutive distinct values of a feature among
//! the node's rows. The split of lowest weighted Gini wins; among equal ones (within 1e-12) the
//! first feature, then the lowest threshold, so the tree is deterministic. A node is split whenever
//! it is impure and some split keeps `min_records` on both sides, even when the split does not
//! lower the Gini index (as on XOR at the root): without pruning, the tree separates every pair of
//! distinct training contexts it can. A leaf's distribution is the class frequencies of its rows.
//!
//! Training on a [`Dataset`]'s distinct rows weighted by their counts grows exactly the tree of
//! the repeated rows: thresholds depend only on the distinct values, Gini only on class sums.

use crate::agents::{ActionDist, MemoryModel};
use crate::error::{Error, Result};
use crate::learn::features::{
    Classifier, ClassifierModel, Dataset, Encoding, frequencies, with_action_count,
};
use crate::world::MAX_ACTIONS;
use serde::{Deserialize, Serialize};

/// Settings of the decision tree learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DecisionTreeParams {
    /// Memory model of the features (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// Feature encoding (default one-hot; set per run, not a setting).
    #[serde(skip)]
    pub encoding: Encoding,
    /// Minimum number of training rows in each child of a split (default 2, KNIME's default).
    pub min_records: u32,
    /// Maximum depth (the root is depth 0); `None` (default) grows the full tree.
    pub max_depth: Option<u32>,
}

impl Default for DecisionTreeParams {
    fn default() -> Self {
        DecisionTreeParams::new(MemoryModel::MODEL3)
    }
}

impl DecisionTreeParams {
    pub fn new(memory: MemoryModel) -> Self {
        DecisionTreeParams {
            memory,
            encoding: Encoding::OneHot,
            min_records: 2,
            max_depth: None,
        }
    }

    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// At least 1.
    pub fn min_records(mut self, min_records: u32) -> Result<Self> {
        self.min_records = min_records;
        self.check()?;
        Ok(self)
    }

    /// `Some(d)` with `d >= 1`, or `None` for no limit.
    pub fn max_depth(mut self, max_depth: Option<u32>) -> Result<Self> {
        self.max_depth = max_depth;
        self.check()?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        if self.min_records == 0 {
            return Err(Error::Invalid("dt: min_records must be at least 1".into()));
        }
        if self.max_depth == Some(0) {
            return Err(Error::Invalid(
                "dt: max_depth must be at least 1 (or unset for no limit)".into(),
            ));
        }
        Ok(())
    }
}

/// One node of a tree; children always come after their parent in [`DecisionTree::nodes`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Node {
    Leaf {
        /// Training rows per action of the schema in the leaf.
        counts: Vec<f64>,
    },
    Split {
        feature: usize,
        /// Rows with `feature <= threshold` go left.
        threshold: f64,
        left: usize,
        right: usize,
    },
}

/// A trained tree; `nodes[0]` is the root.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DecisionTree {
    pub nodes: Vec<Node>,
}

impl DecisionTree {
    /// Grows the tree on a dataset's weighted distinct rows.
    pub fn grow(data: &Dataset, min_records: u32, max_depth: Option<u32>) -> DecisionTree {
        let min = f64::from(min_records);
        let actions = data.actions();
        let mut nodes = vec![Node::Leaf { counts: Vec::new() }];
        // (node index, rows, depth)
        let mut work = vec![(0usize, (0..data.len()).collect::<Vec<_>>(), 0u32)];
        while let Some((at, rows, depth)) = work.pop() {
            let counts = class_sums(data, &rows);
            let impure = counts.iter().filter(|&&c| c > 0.0).count() > 1;
            let may_grow = max_depth.is_none_or(|d| depth < d);
            let split = if impure && may_grow {
                with_action_count!(actions, N => best_split::<N>(data, &rows, &counts, min))
            } else {
                None
            };
            match split {
                None => {
                    nodes[at] = Node::Leaf {
                        counts: counts[..actions].to_vec(),
                    }
                }
                Some((feature, threshold)) => {
                    let (l, r): (Vec<usize>, Vec<usize>) = rows
                        .iter()
                        .partition(|&&i| data.row(i).features[feature] <= threshold);
                    let (left, right) = (nodes.len(), nodes.len() + 1);
                    let empty = Node::Leaf { counts: Vec::new() };
                    nodes.push(empty.clone());
                    nodes.push(empty);
                    nodes[at] = Node::Split {
                        feature,
                        threshold,
                        left,
                        right,
                    };
                    work.push((right, r, depth + 1));
                    work.push((left, l, depth + 1));
                }
            }
        }
        DecisionTree { nodes }
    }

    /// The leaf a feature vector falls in.
    pub fn leaf(&self, features: &[f64]) -> &[f64] {
        let mut at = 0;
        loop {
            match &self.nodes[at] {
                Node::Leaf { counts } => return counts,
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    at = if features[*feature] <= *threshold {
                        *left
                    } else {
                        *right
                    }
                }
            }
        }
    }

    /// Depth of the deepest leaf.
    pub fn depth(&self) -> usize {
        fn go(t: &DecisionTree, at: usize) -> usize {
            match &t.nodes[at] {
                Node::Leaf { .. } => 0,
                Node::Split { left, right, .. } => 1 + go(t, *left).max(go(t, *right)),
            }
        }
        go(self, 0)
    }
}

/// Class sums in a fixed array (zeros past the schema's actions, which add nothing to a Gini
/// index), so the split search does not allocate.
fn class_sums(data: &Dataset, rows: &[usize]) -> [f64; MAX_ACTIONS] {
    let mut out = [0.0; MAX_ACTIONS];
    for &i in rows {
        for (o, &c) in out.iter_mut().zip(data.row(i).counts) {
            *o += f64::from(c);
        }
    }
    out
}

/// `weight * gini`: `w - sum(c^2) / w`, the impurity a child adds to a split.
fn weighted_gini<const N: usize>(counts: &[f64; N]) -> f64 {
    let w: f64 = counts.iter().sum();
    if w == 0.0 {
        0.0
    } else {
        w - counts.iter().map(|c| c * c).sum::<f64>() / w
    }
}

/// The (feature, threshold) of lowest weighted Gini with at least `min` rows on each side, for
/// `N` actions and the rows' class sums `sums` (the counts past `N` are zero, and adding zeros
/// changes no sum: the split is the one of any `N` at least the schema's actions).
fn best_split<const N: usize>(
    data: &Dataset,
    rows: &[usize],
    sums: &[f64; MAX_ACTIONS],
    min: f64,
) -> Option<(usize, f64)> {
    let mut total = [0.0; N];
    total.copy_from_slice(&sums[..N]);
    let weight: f64 = total.iter().sum();
    let mut best: Option<(f64, usize, f64)> = None;
    let mut order = rows.to_vec();
    for f in 0..data.width() {
        order.sort_by(|&a, &b| data.row(a).features[f].total_cmp(&data.row(b).features[f]));
        let mut left = [0.0; N];
        for (n, &i) in order.iter().enumerate() {
            let row = data.row(i);
            for (l, &c) in left.iter_mut().zip(row.counts) {
                *l += f64::from(c);
            }
            let Some(&next) = order.get(n + 1) else { break };
            let (v, w) = (row.features[f], data.row(next).features[f]);
            if v == w {
                continue;
            }
            let wl: f64 = left.iter().sum();
            if wl < min || weight - wl < min {
                continue;
            }
            let mut right = total;
            for (r, l) in right.iter_mut().zip(&left) {
                *r -= l;
            }
            let impurity = weighted_gini(&left) + weighted_gini(&right);
            if best.is_none_or(|(b, _, _)| impurity < b - 1e-12 * weight) {
                best = Some((impurity, f, (v + w) / 2.0));
            }
        }
    }
    best.map(|(_, f, t)| (f, t))
}

impl Classifier for DecisionTree {
    fn classify(&self, features: &[f64], out: &mut ActionDist) {
        *out = frequencies(self.leaf(features));
    }

    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String> {
        if self.nodes.is_empty() {
            return Err("dt: the tree has no nodes".into());
        }
        for (i, node) in self.nodes.iter().enumerate() {
            match node {
                Node::Leaf { counts } => {
                    if counts.len() != actions {
                        return Err(format!(
                            "dt: leaf {i} counts {} actions, the schema has {actions}",
                            counts.len()
                        ));
                    }
                    if counts.iter().any(|c| !c.is_finite() || *c < 0.0) {
                        return Err(format!("dt: leaf {i} has a negative or non-finite count"));
                    }
                }
                Node::Split {
                    feature,
                    threshold,
                    left,
                    right,
                } => {
                    if *feature >= width {
                        return Err(format!(
                            "dt: node {i} splits on feature {feature}; there are {width}"
                        ));
                    }
                    if !threshold.is_finite() {
                        return Err(format!("dt: node {i} has a non-finite threshold"));
                    }
                    // Children after their parent rule out cycles.
                    for c in [left, right] {
                        if *c <= i || *c >= self.nodes.len() {
                            return Err(format!("dt: node {i} has an invalid child {c}"));
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// A decision tree acting as a policy.
pub type DecisionTreeModel = ClassifierModel<DecisionTree>;

super::features::feature_learner!(DecisionTreeParams => DecisionTreeModel, |p, data| DecisionTree::grow(data, p.min_records, p.max_depth));

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, Policy, StrategyKind, argmax};
    use crate::learn::Learner;
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::{context_at, trace};
    use crate::trace::Trace;
    use crate::world::Action;
    use crate::world::{RandomMapParams, training_maps};
    use proptest::prelude::*;

    /// Up when the `left` bit is set, down otherwise; the other bits are noise.
    fn left_bit_data() -> Vec<Trace> {
        let steps: Vec<(u8, Action)> = (0..16u8)
            .map(|x| {
                (
                    x,
                    if x & 0b0010 != 0 {
                        Action::UP
                    } else {
                        Action::DOWN
                    },
                )
            })
            .collect();
        vec![trace(&steps)]
    }

    #[test]
    fn splits_on_the_one_informative_bit() {
        let params = DecisionTreeParams::new(MemoryModel::MODEL1);
        let model = params.fit(&left_bit_data(), "left").unwrap();
        let tree = model.classifier();
        // One split on feature 2 (the `left` bit, columns up,down,left,right) and two pure leaves.
        assert_eq!(tree.nodes.len(), 3);
        assert_eq!(
            tree.nodes[0],
            Node::Split {
                feature: 2,
                threshold: 0.5,
                left: 1,
                right: 2
            }
        );
        assert_eq!(
            tree.nodes[1],
            Node::Leaf {
                counts: vec![0.0, 8.0, 0.0, 0.0, 0.0]
            }
        );
        assert_eq!(
            tree.nodes[2],
            Node::Leaf {
                counts: vec![8.0, 0.0, 0.0, 0.0, 0.0]
            }
        );
        // Codes: the code has `left` as bit 1, so no single threshold separates: a deeper tree,
        // still exact on every perception.
        let codes = params
            .encoding(Encoding::Codes)
            .fit(&left_bit_data(), "l")
            .unwrap();
        let mut w = ContextWindow::new();
        for x in 0..16u8 {
            w.push_perception(crate::world::Perception::from_code(x).unwrap());
            let d = codes.distribution(MemoryModel::MODEL1.context(&w));
            let want = if x & 2 != 0 { Action::UP } else { Action::DOWN };
            assert_eq!(d[want.index()], 1.0);
        }
    }

    #[test]
    fn splits_a_three_valued_feature_by_hand() {
        use crate::learn::features::tests::{close, foreign_ctx, foreign_data};
        // Columns bump, none, some, lots; root fwd 3, turn_l 2, turn_r 1. Weighted Gini of the
        // splits with 2 rows a side: bump 2 + 1 = 3, none 2.5 + 0, lots 0 + (3 - 5/3) = 4/3
        // (some leaves one row on the right). `lots` wins; its right child {turn_l 2, turn_r 1}
        // could split only on bump, leaving one row: a leaf.
        let model = DecisionTreeParams::new(MemoryModel::MODEL1)
            .fit(&foreign_data(), "robot")
            .unwrap();
        let nodes = &model.classifier().nodes;
        assert_eq!(
            nodes[0],
            Node::Split {
                feature: 3,
                threshold: 0.5,
                left: 1,
                right: 2
            }
        );
        assert_eq!(
            nodes[1],
            Node::Leaf {
                counts: vec![3.0, 0.0, 0.0]
            }
        );
        assert_eq!(
            nodes[2],
            Node::Leaf {
                counts: vec![0.0, 2.0, 1.0]
            }
        );
        close(
            model.distribution(foreign_ctx(Some((1, 2)))),
            [0.0, 2.0 / 3.0, 1.0 / 3.0],
        );
        close(
            model.distribution(foreign_ctx(Some((1, 0)))),
            [1.0, 0.0, 0.0],
        );
        // The unknown perception has 1/3 in `lots`: left of 0.5.
        close(model.distribution(foreign_ctx(None)), [1.0, 0.0, 0.0]);
        // One record a side: bump separates turn_l from turn_r.
        let fine = DecisionTreeParams::new(MemoryModel::MODEL1)
            .min_records(1)
            .unwrap()
            .fit(&foreign_data(), "robot")
            .unwrap();
        close(
            fine.distribution(foreign_ctx(Some((1, 2)))),
            [0.0, 0.0, 1.0],
        );
        assert_eq!(*fine.schema(), *crate::learn::features::tests::foreign());
    }

    #[test]
    fn gini_picks_the_purer_split_and_min_records_limits_it() {
        // Model 1 codes, rows (x, action): x=0: up x3; x=1: up x1, down x1; x=2: down x3.
        // Split at 0.5: left {up 3} gini 0, right {up 1, down 4}: 5 - (1 + 16)/5 = 1.6.
        // Split at 1.5: left {up 4, down 1}: 1.6, right {down 3}: 0. Equal: the lower threshold
        // wins. Then {x=1, x=2} splits at 1.5 into {up 1, down 1} and {down 3}.
        let t = trace(&[
            (0, Action::UP),
            (0, Action::UP),
            (0, Action::UP),
            (1, Action::UP),
            (1, Action::DOWN),
            (2, Action::DOWN),
            (2, Action::DOWN),
            (2, Action::DOWN),
        ]);
        let p = DecisionTreeParams::new(MemoryModel::MODEL1).encoding(Encoding::Codes);
        let tree = p.fit(std::slice::from_ref(&t), "g").unwrap();
        let nodes = &tree.classifier().nodes;
        assert!(matches!(nodes[0], Node::Split { feature: 0, threshold, .. } if threshold == 0.5));
        let m1 = MemoryModel::MODEL1;
        assert_eq!(
            tree.distribution(context_at(&t, m1, 3))[..5],
            [0.5, 0.5, 0.0, 0.0, 0.0]
        );
        // With 3 records per child, only the 0.5 and 1.5 splits at the root qualify, and the
        // right child (5 rows) cannot be split again.
        let tree = p
            .clone()
            .min_records(3)
            .unwrap()
            .fit(std::slice::from_ref(&t), "g")
            .unwrap();
        assert_eq!(tree.classifier().nodes.len(), 3);
        assert_eq!(
            tree.distribution(context_at(&t, m1, 3))[..5],
            [0.2, 0.8, 0.0, 0.0, 0.0]
        );
        let stump = p.max_depth(Some(1)).unwrap().fit(&[t], "g").unwrap();
        assert_eq!(stump.classifier().depth(), 1);
    }

    #[test]
    fn invalid_settings_and_models_are_errors() {
        let p = DecisionTreeParams::default();
        assert!(p.clone().min_records(0).is_err());
        assert!(p.clone().max_depth(Some(0)).is_err());
        assert!(p.fit(&[Trace::default()], "x").is_err());
        let bad = r#"{"label":"x","memory":{"perceptions":1,"actions":0},"encoding":"onehot",
            "classifier":{"nodes":[{"split":{"feature":9,"threshold":0.5,"left":1,"right":2}},
            {"leaf":{"counts":[1,0,0,0,0]}},{"leaf":{"counts":[1,0,0,0,0]}}]}}"#;
        assert!(serde_json::from_str::<DecisionTreeModel>(bad).is_err());
        let cyclic = bad
            .replace("\"feature\":9", "\"feature\":0")
            .replace("\"left\":1", "\"left\":0");
        assert!(serde_json::from_str::<DecisionTreeModel>(&cyclic).is_err());
    }

    #[test]
    fn serde_round_trip_keeps_the_model() {
        let model = DecisionTreeParams::new(MemoryModel::MODEL1)
            .fit(&left_bit_data(), "left")
            .unwrap();
        let json = serde_json::to_string(&model).unwrap();
        let back: DecisionTreeModel = serde_json::from_str(&json).unwrap();
        assert_eq!(back.classifier(), model.classifier());
        assert_eq!(back.label(), "left");
        let params: DecisionTreeParams = serde_json::from_str(r#"{"max_depth":4}"#).unwrap();
        assert_eq!(params.max_depth, Some(4));
        assert_eq!(params.min_records, 2);
    }

    /// The thesis's headline cloning result: Model 1 DT clones `walk` perfectly (Figure 7).
    #[test]
    fn clone_of_walk_predicts_walk_on_a_random_map() {
        let kind = StrategyKind::WALK;
        let traces: Vec<Trace> = training_maps()
            .iter()
            .enumerate()
            .map(|(i, map)| {
                let seed = 100 + i as u64;
                crate::trace::record(map, &mut kind.build(seed), None, 1500, seed).unwrap()
            })
            .collect();
        let model = DecisionTreeParams::new(MemoryModel::MODEL1)
            .fit(&traces, "walk")
            .unwrap();
        for seed in [1, 2, 3] {
            let map = RandomMapParams::default().generate(seed).unwrap();
            let test = crate::trace::record(&map, &mut kind.build(seed), None, 1500, seed).unwrap();
            let mut w = ContextWindow::new();
            for o in &test.observations {
                w.push_perception(o.perception);
                let ctx = MemoryModel::MODEL1.context(&w);
                assert_eq!(argmax(&model.distribution(ctx)), o.action);
                w.push_action(o.action);
            }
        }
    }

    /// Our tree against smartcore's CART (Gini, no depth limit, min 1 sample per leaf) on the
    /// expanded rows: on training contexts both reproduce the leaf majority. They may differ only
    /// where classes tie in a leaf (each breaks the tie its own way), which we skip.
    #[test]
    fn agrees_with_smartcore_on_training_contexts() {
        use smartcore::linalg::basic::matrix::DenseMatrix;
        use smartcore::tree::decision_tree_classifier::{
            DecisionTreeClassifier, DecisionTreeClassifierParameters,
        };
        for kind in [StrategyKind::ZIGZAG, StrategyKind::RND_CRASH] {
            let traces: Vec<Trace> = training_maps()
                .iter()
                .take(3)
                .map(|map| crate::trace::record(map, &mut kind.build(5), None, 600, 5).unwrap())
                .collect();
            for memory in [MemoryModel::MODEL1, MemoryModel::MODEL3] {
                let params = DecisionTreeParams::new(memory).min_records(1).unwrap();
                let ours = params.fit(&traces, "x").unwrap();
                let data = Dataset::from_traces(&traces, memory, Encoding::OneHot).unwrap();
                let (xs, ys) = data.expanded();
                let x = DenseMatrix::from_2d_vec(&xs).unwrap();
                let y: Vec<u32> = ys.iter().map(|&a| u32::from(a)).collect();
                let sc = DecisionTreeClassifier::fit(
                    &x,
                    &y,
                    DecisionTreeClassifierParameters::default(),
                )
                .unwrap();
                let rows: Vec<Vec<f64>> = data.rows().map(|r| r.features.to_vec()).collect();
                let theirs = sc
                    .predict(&DenseMatrix::from_2d_vec(&rows).unwrap())
                    .unwrap();
                let (mut compared, mut agree) = (0, 0);
                for (i, row) in data.rows().enumerate() {
                    let d = ours.distribution(row.context);
                    let top = d.iter().cloned().fold(0.0, f64::max);
                    if d.iter().filter(|&&p| p == top).count() > 1 {
                        continue;
                    }
                    compared += 1;
                    // Ours splits every impure node, so each training context gets its own leaf and
                    // the leaf's majority is the context's own majority action.
                    let counts = row.counts;
                    let majority = (0..5)
                        .max_by_key(|&a| (counts[a], std::cmp::Reverse(a)))
                        .unwrap();
                    assert_eq!(
                        argmax(&d).code() as usize,
                        majority,
                        "{kind:?} {memory}: not the context's majority"
                    );
                    agree += usize::from(u32::from(argmax(&d).code()) == theirs[i]);
                }
                eprintln!(
                    "dt vs smartcore {kind:?} {memory}: {agree}/{compared} agree, {} tied leaves \
                     skipped",
                    data.len() - compared
                );
                assert!(compared > 3, "{kind:?} {memory}: {compared} compared");
                // smartcore stops where no split lowers the Gini index (an XOR-like pair of contexts),
                // leaving a mixed leaf whose majority it gives to both: it may differ there.
                assert!(
                    agree * 5 >= compared * 4,
                    "{kind:?} {memory}: {agree}/{compared}"
                );
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            let model = DecisionTreeParams::new(memory).encoding(encoding).fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
