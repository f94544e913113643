//! `knn`: k nearest neighbours (KNIME's K Nearest Neighbor node, `k = 3` by default), Euclidean
//! distance on the encoded features, each neighbour one vote.
//!
//! Thousands of training rows share a few hundred contexts, so neighbours are often equidistant
//! and "the k nearest" is not one set. We make the vote well defined and deterministic: with
//! `d_k` the distance of the k-th nearest training row, every row closer than `d_k` votes with
//! weight 1, and the rows at exactly `d_k` share the votes left (`k` minus the closer rows) in
//! proportion to their number. That is the expected vote when the tie is broken uniformly at
//! random, the total vote is always `k` (or every row when there are fewer), and it depends only on
//! how many rows of each class sit at each distance, so weighted distinct rows give exactly the
//! vote of the repeated rows. Features are small integers, so squared distances are exact and
//! ties are exact. The distribution is the vote shares.

use crate::agents::{ActionDist, MemoryModel};
use crate::error::{Error, Result};
use crate::learn::features::{
    Classifier, ClassifierModel, Dataset, Encoding, RowIndex, check_rows, normalise,
};
use serde::{Deserialize, Serialize};

/// Settings of the k-nearest-neighbour learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KnnParams {
    /// Memory model of the features (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// Feature encoding (default one-hot; set per run, not a setting).
    #[serde(skip)]
    pub encoding: Encoding,
    /// Number of neighbours that vote (default 3, KNIME's default).
    pub k: u32,
}

impl Default for KnnParams {
    fn default() -> Self {
        KnnParams::new(MemoryModel::MODEL3)
    }
}

impl KnnParams {
    pub fn new(memory: MemoryModel) -> Self {
        KnnParams {
            memory,
            encoding: Encoding::OneHot,
            k: 3,
        }
    }

    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// At least 1.
    pub fn k(mut self, k: u32) -> Result<Self> {
        self.k = k;
        self.check()?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        if self.k == 0 {
            return Err(Error::Invalid("knn: k must be at least 1".into()));
        }
        Ok(())
    }
}

/// The stored training rows.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Knn {
    k: u32,
    width: usize,
    /// Row-major features of the distinct training rows.
    features: Vec<f64>,
    /// Per-action counts of each distinct row.
    counts: Vec<Vec<u32>>,
    #[serde(skip)]
    index: RowIndex,
}

impl Knn {
    /// `k` neighbours among the rows `features` (row-major, `width` each) with their per-action
    /// `counts`.
    pub fn new(k: u32, width: usize, features: Vec<f64>, counts: Vec<Vec<u32>>) -> Knn {
        Knn {
            k,
            width,
            features,
            counts,
            index: RowIndex::default(),
        }
    }

    pub fn from_dataset(data: &Dataset, k: u32) -> Knn {
        Knn::new(k, data.width(), data.features().to_vec(), data.counts())
    }

    pub fn k(&self) -> u32 {
        self.k
    }
}

impl Classifier for Knn {
    fn classify(&self, x: &[f64], out: &mut ActionDist) {
        let k = f64::from(self.k);
        // Each row's distance once (the walk below makes a pass per distinct distance).
        let distances = self
            .index
            .distances(&self.features, self.width, &self.counts, x);
        let rows = self.index.get(&self.features, self.width, &self.counts);
        // Walk the distinct distances upwards (one pass each) until k rows are covered: `level`
        // is then d_k, `closer` the weight strictly inside it.
        let mut closer = 0.0;
        let mut level = f64::NEG_INFINITY;
        let mut at_level = 0.0;
        loop {
            let mut next = f64::INFINITY;
            let mut weight = 0.0;
            for (&d, &w) in distances.iter().zip(&rows.weights) {
                if w == 0.0 {
                    continue;
                }
                if d > level {
                    if d < next {
                        next = d;
                        weight = w;
                    } else if d == next {
                        weight += w;
                    }
                }
            }
            if next == f64::INFINITY {
                break; // fewer than k rows in all: every row votes fully
            }
            closer += at_level;
            level = next;
            at_level = weight;
            if closer + at_level >= k {
                break;
            }
        }
        let share = ((k - closer) / at_level).min(1.0);
        *out = [0.0; crate::world::MAX_ACTIONS];
        for (r, &d) in distances.iter().enumerate() {
            let vote = if d < level {
                1.0
            } else if d == level {
                share
            } else {
                continue;
            };
            for (o, &c) in out.iter_mut().zip(&self.counts[r]) {
                *o += vote * f64::from(c);
            }
        }
        normalise(out, self.counts[0].len());
    }

    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String> {
        if self.k == 0 {
            return Err("knn: k must be at least 1".into());
        }
        check_rows(
            "knn",
            self.width,
            &self.features,
            &self.counts,
            width,
            actions,
        )
    }
}

/// A k-nearest-neighbour classifier acting as a policy.
pub type KnnModel = ClassifierModel<Knn>;

super::features::feature_learner!(KnnParams => KnnModel, |p, data| Knn::from_dataset(data, p.k));

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, Policy, StrategyKind, argmax};
    use crate::learn::Learner;
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::{close, ctx1, trace};
    use crate::trace::Trace;
    use crate::world::Action;
    use crate::world::{Perception, training_maps};
    use proptest::prelude::*;

    #[test]
    fn neighbours_counted_by_hand() {
        // Model 1, codes: x=0 up x1, x=1 down x2, x=3 left x1, x=5 right x5.
        let mut steps = vec![(0, Action::UP), (1, Action::DOWN), (1, Action::DOWN)];
        steps.push((3, Action::LEFT));
        steps.extend([(5, Action::RIGHT); 5]);
        let traces = [trace(&steps)];
        let p = KnnParams::new(MemoryModel::MODEL1).encoding(Encoding::Codes);
        let m = p.fit(&traces, "h").unwrap();
        // x=2: squared distances 4, 1, 1, 9. The 3 nearest: both downs and the left (d^2 = 1).
        close(
            m.distribution(ctx1(2)),
            [0.0, 2.0 / 3.0, 1.0 / 3.0, 0.0, 0.0],
        );
        // x=4: d^2 16, 9, 1, 1: six rows tie at d^2 = 1 (1 left, 5 right) for 3 votes, half each.
        close(
            m.distribution(ctx1(4)),
            [0.0, 0.0, 0.5 / 3.0, 2.5 / 3.0, 0.0],
        );
        // x=0: itself (d^2 0), then both downs (d^2 1) make 3.
        close(
            m.distribution(ctx1(0)),
            [1.0 / 3.0, 2.0 / 3.0, 0.0, 0.0, 0.0],
        );
        // k = 4 at x=2: 3 rows at d^2 = 1, then the up at d^2 = 4 completes the vote.
        let m4 = p.clone().k(4).unwrap().fit(&traces, "h").unwrap();
        close(m4.distribution(ctx1(2)), [0.25, 0.5, 0.25, 0.0, 0.0]);
        // k = 20 > 9 rows: everyone votes.
        let m20 = p.k(20).unwrap().fit(&traces, "h").unwrap();
        close(
            m20.distribution(ctx1(2)),
            [1.0 / 9.0, 2.0 / 9.0, 1.0 / 9.0, 5.0 / 9.0, 0.0],
        );
    }

    #[test]
    fn votes_on_a_three_valued_feature_by_hand() {
        use crate::learn::features::tests::{foreign_ctx, foreign_data};
        // Query (no, some) = [0, 0, 1, 0]: (yes, some) fwd x1 at d^2 = 1, then (no, none) fwd x2
        // and (no, lots) turn_l x2 at d^2 = 2 share the 2 votes left: fwd 1 + 1, turn_l 1.
        let m = KnnParams::new(MemoryModel::MODEL1)
            .fit(&foreign_data(), "robot")
            .unwrap();
        close(
            m.distribution(foreign_ctx(Some((0, 1)))),
            [2.0 / 3.0, 1.0 / 3.0, 0.0],
        );
        // Query (yes, lots) itself (turn_r x1), then (no, lots) turn_l x2 at d^2 = 1.
        close(
            m.distribution(foreign_ctx(Some((1, 2)))),
            [0.0, 2.0 / 3.0, 1.0 / 3.0],
        );
        // Codes: query code 4 = (yes, some); rows at codes 0 (fwd 2), 4 (fwd 1), 2 (turn_l 2),
        // 5 (turn_r 1): d^2 = 0 and 1 give two votes, the two turn_l rows at 4 share the third.
        let c = KnnParams::new(MemoryModel::MODEL1)
            .encoding(Encoding::Codes)
            .fit(&foreign_data(), "robot")
            .unwrap();
        close(c.distribution(foreign_ctx(Some((1, 1)))), [1.0 / 3.0; 3]);
    }

    #[test]
    fn invalid_settings_are_errors() {
        assert!(KnnParams::default().k(0).is_err());
        let bad = r#"{"label":"x","memory":{"perceptions":1,"actions":0},"encoding":"codes",
            "classifier":{"k":3,"width":1,"features":[0.0,1.0],"counts":[[1,0,0,0,0]]}}"#;
        assert!(serde_json::from_str::<KnnModel>(bad).is_err());
        let good = bad.replace("[0.0,1.0]", "[0.0]");
        let m: KnnModel = serde_json::from_str(&good).unwrap();
        assert_eq!(m.distribution(ctx1(7))[..5], [1.0, 0.0, 0.0, 0.0, 0.0]);
    }

    /// Against smartcore's KNN (k = 3, Euclidean, uniform weights) on the repeated rows, probed on
    /// every complete context. When all
    /// rows within our d_k share one class, every valid choice of 3 nearest neighbours does too, so
    /// the predictions must agree; elsewhere smartcore breaks distance ties by its search order
    /// and may pick another class than our tie-shared vote, so those contexts are only counted.
    #[test]
    fn agrees_with_smartcore_where_the_neighbourhood_is_unanimous() {
        use smartcore::algorithm::neighbour::KNNAlgorithmName;
        use smartcore::linalg::basic::matrix::DenseMatrix;
        use smartcore::neighbors::knn_classifier::{KNNClassifier, KNNClassifierParameters};
        let cases = [
            (StrategyKind::WALK, MemoryModel::MODEL1),
            (StrategyKind::ZIGZAG, MemoryModel::MODEL3),
            (StrategyKind::RND_CRASH, MemoryModel::MODEL3),
        ];
        for (kind, memory) in cases {
            let record = |skip: usize, steps: usize| -> Vec<Trace> {
                training_maps()
                    .iter()
                    .skip(skip)
                    .map(|map| {
                        crate::trace::record(map, &mut kind.build(9), None, steps, 9).unwrap()
                    })
                    .collect()
            };
            let traces = record(0, 600);
            let ours = KnnParams::new(memory).fit(&traces, "z").unwrap();
            let data = Dataset::from_traces(&traces, memory, Encoding::OneHot).unwrap();
            let (xs, ys) = data.expanded();
            let y: Vec<u32> = ys.iter().map(|&a| u32::from(a)).collect();
            let params = KNNClassifierParameters::default()
                .with_k(3)
                .with_algorithm(KNNAlgorithmName::LinearSearch);
            let sc =
                KNNClassifier::fit(&DenseMatrix::from_2d_vec(&xs).unwrap(), &y, params).unwrap();
            // Every complete context of the memory, seen in training or not.
            let mut probe = Vec::new();
            for code in 0..16 * 16 * 5u16 {
                let mut w = ContextWindow::new();
                w.push_perception(Perception::from_code((code / 80) as u8).unwrap());
                w.push_action(Action::GRID[usize::from(code / 16 % 5)]);
                w.push_perception(Perception::from_code((code % 16) as u8).unwrap());
                probe.push(memory.context(&w));
            }
            probe.sort();
            probe.dedup();
            let rows: Vec<Vec<f64>> = probe
                .iter()
                .map(|&c| Encoding::OneHot.encode(memory, &crate::world::Schema::bits4(), c))
                .collect();
            let theirs = sc
                .predict(&DenseMatrix::from_2d_vec(&rows).unwrap())
                .unwrap();
            let (mut unanimous, mut other_agree, mut other) = (0, 0, 0);
            for (i, &ctx) in probe.iter().enumerate() {
                let d = ours.distribution(ctx);
                let same = u32::from(argmax(&d).code()) == theirs[i];
                if d.contains(&1.0) {
                    unanimous += 1;
                    assert!(same, "{memory}: context {ctx:?} {d:?}");
                } else {
                    other += 1;
                    other_agree += usize::from(same);
                }
            }
            eprintln!(
                "knn vs smartcore {kind:?} {memory}: {unanimous} unanimous contexts agree, \
                 {other_agree}/{other} split-vote contexts agree"
            );
            assert!(unanimous >= 3, "{memory}: {unanimous} unanimous contexts");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            k in 1u32..8,
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            let model = KnnParams::new(memory).encoding(encoding).k(k).unwrap()
                .fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
