//! `nb`: categorical naive Bayes (KNIME's Naive Bayes Learner on nominal columns).
//!
//! Every feature column is a categorical variable whose categories are its possible values
//! ([`Encoding::categories`]: 2 for a bit, 17 perception or 6 action codes, padding included). The
//! posterior of action `c` given features `v_1..v_n` is proportional to
//!
//! `P(c) * prod_f P(v_f | c)`, with `P(c) = n_c / n` and
//! `P(v | c) = (n_{f,v,c} + alpha) / (n_c + alpha * V_f)`,
//!
//! where `n_c` counts the training rows of action `c`, `n_{f,v,c}` those of them with value `v` in
//! column `f`, `V_f` the number of categories of column `f`, and `alpha` the Laplace pseudo-count
//! (default 1). The prior is not smoothed, as in KNIME: an action never seen in training keeps
//! probability 0. Counts of weighted distinct rows are the counts of the repeated rows.

use crate::agents::{ActionDist, MemoryModel};
use crate::error::Result;
use crate::learn::features::{Classifier, ClassifierModel, Dataset, Encoding, normalise, positive};
use crate::world::Action;
use serde::{Deserialize, Serialize};

/// Settings of the naive Bayes learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NaiveBayesParams {
    /// Memory model of the features (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// Feature encoding (default one-hot: every bit its own two-valued column; set per run, not a setting).
    #[serde(skip)]
    pub encoding: Encoding,
    /// Laplace pseudo-count added to every (column, value, action) count (default 1, > 0).
    pub alpha: f64,
}

impl Default for NaiveBayesParams {
    fn default() -> Self {
        NaiveBayesParams::new(MemoryModel::MODEL3)
    }
}

impl NaiveBayesParams {
    pub fn new(memory: MemoryModel) -> Self {
        NaiveBayesParams {
            memory,
            encoding: Encoding::OneHot,
            alpha: 1.0,
        }
    }

    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// A finite number > 0.
    pub fn alpha(mut self, alpha: f64) -> Result<Self> {
        self.alpha = alpha;
        self.check()?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        positive("nb: alpha", self.alpha)?;
        Ok(())
    }
}

/// The trained log-probabilities.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NaiveBayes {
    /// `ln P(c)`, `-inf` for an action never seen.
    pub log_prior: [f64; Action::GRID_COUNT],
    /// `log_likelihood[f][v][c] = ln P(v | c)` for column `f`.
    pub log_likelihood: Vec<Vec<[f64; Action::GRID_COUNT]>>,
}

impl NaiveBayes {
    pub fn from_dataset(data: &Dataset, alpha: f64) -> NaiveBayes {
        let categories = data.encoding().categories(data.memory());
        let totals = data.class_totals();
        let n: u64 = totals.iter().sum();
        let log_prior = totals.map(|c| (c as f64 / n as f64).ln());
        let mut counts: Vec<Vec<[f64; Action::GRID_COUNT]>> = categories
            .iter()
            .map(|&v| vec![[0.0; Action::GRID_COUNT]; v])
            .collect();
        for row in data.rows() {
            for (f, &value) in row.features.iter().enumerate() {
                let cell = &mut counts[f][value as usize];
                for (c, &k) in cell.iter_mut().zip(row.counts) {
                    *c += f64::from(k);
                }
            }
        }
        let log_likelihood = counts
            .into_iter()
            .map(|column| {
                let v = column.len() as f64;
                column
                    .into_iter()
                    .map(|cell| {
                        let mut out = [0.0; Action::GRID_COUNT];
                        for c in 0..Action::GRID_COUNT {
                            let denom = totals[c] as f64 + alpha * v;
                            out[c] = ((cell[c] + alpha) / denom).ln();
                        }
                        out
                    })
                    .collect()
            })
            .collect();
        NaiveBayes {
            log_prior,
            log_likelihood,
        }
    }
}

impl Classifier for NaiveBayes {
    fn classify(&self, x: &[f64], out: &mut ActionDist) {
        let mut log_post = self.log_prior;
        for (column, &value) in self.log_likelihood.iter().zip(x) {
            let v = (value.max(0.0) as usize).min(column.len() - 1);
            for (p, l) in log_post.iter_mut().zip(&column[v]) {
                *p += l;
            }
        }
        // Subtracting the largest log-posterior keeps exp from underflowing on long memories.
        let top = log_post.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        for (o, l) in out.iter_mut().zip(&log_post) {
            *o = (l - top).exp();
        }
        normalise(out);
    }

    fn check(&self, width: usize) -> std::result::Result<(), String> {
        if self.log_likelihood.len() != width {
            return Err(format!(
                "nb: {} columns, the encoding has {width}",
                self.log_likelihood.len()
            ));
        }
        if self.log_prior.iter().all(|&p| p == f64::NEG_INFINITY) {
            return Err("nb: every action has prior 0".into());
        }
        if self.log_prior.iter().any(|p| p.is_nan() || *p > 0.0) {
            return Err("nb: a log prior is not a log-probability".into());
        }
        for (f, column) in self.log_likelihood.iter().enumerate() {
            if column.is_empty() {
                return Err(format!("nb: column {f} has no categories"));
            }
            if column.iter().flatten().any(|l| !l.is_finite() || *l > 0.0) {
                return Err(format!("nb: column {f} has an invalid log-likelihood"));
            }
        }
        Ok(())
    }
}

/// A naive Bayes classifier acting as a policy.
pub type NaiveBayesModel = ClassifierModel<NaiveBayes>;

super::features::feature_learner!(NaiveBayesParams => NaiveBayesModel, |p, data| NaiveBayes::from_dataset(data, p.alpha));

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::Policy;
    use crate::learn::Learner;
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::{context_at, trace};
    use proptest::prelude::*;

    #[test]
    fn posterior_computed_by_hand() {
        // Model 2, codes, one trace: (x, y) = (1, up), (1, up), (2, down), (1, down).
        // Rows (x_{t-1}, x_t; y): (16, 1; up), (1, 1; up), (1, 2; down), (2, 1; down).
        // n_up = 2, n_down = 2, priors 1/2 each; V = 17 for both columns, alpha = 1.
        // Query the last step (2, 1):
        //   up:   P(x_{t-1}=2 | up)   = (0+1)/(2+17) = 1/19, P(x_t=1 | up)   = (2+1)/19 = 3/19
        //   down (rows (1, 2) and (2, 1)): P(x_{t-1}=2 | down) = (1+1)/19 = 2/19,
        //         P(x_t=1 | down) = (1+1)/19 = 2/19
        //   scores: up 1/2 * 3/361, down 1/2 * 4/361 -> P(up) = 3/7, P(down) = 4/7.
        let t = trace(&[
            (1, Action::UP),
            (1, Action::UP),
            (2, Action::DOWN),
            (1, Action::DOWN),
        ]);
        let m2 = MemoryModel::MODEL2;
        let model = NaiveBayesParams::new(m2)
            .encoding(Encoding::Codes)
            .fit(std::slice::from_ref(&t), "nb")
            .unwrap();
        let d = model.distribution(context_at(&t, m2, 3));
        assert!((d[0] - 3.0 / 7.0).abs() < 1e-12, "{d:?}");
        assert!((d[1] - 4.0 / 7.0).abs() < 1e-12, "{d:?}");
        assert!(
            d[2..].iter().all(|&p| p == 0.0),
            "unseen actions have prior 0"
        );
        // alpha = 2 at the first step (16, 1): up: (1+2)/(2+34) * (2+2)/36 = 12/1296,
        // down: (0+2)/36 * (1+2)/36 = 6/1296 -> P(up) = 2/3.
        let a2 = NaiveBayesParams::new(m2)
            .encoding(Encoding::Codes)
            .alpha(2.0)
            .unwrap()
            .fit(std::slice::from_ref(&t), "nb")
            .unwrap();
        let d = a2.distribution(context_at(&t, m2, 0));
        assert!((d[0] - 2.0 / 3.0).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn onehot_columns_are_two_valued() {
        // Model 1, one-hot: x = 8 (up bit) -> up twice; x = 4 (down bit) -> down once.
        // Query x = 8 (bits 1,0,0,0); V = 2 per column, alpha = 1, priors 2/3 and 1/3.
        //   up:   bit up=1: (2+1)/4, down=0: 3/4, left=0: 3/4, right=0: 3/4 -> 81/256 * 2/3
        //   down: bit up=1: (0+1)/3, down=0: 1/3, left=0: 2/3, right=0: 2/3 -> 4/81 * 1/3
        let t = trace(&[(8, Action::UP), (8, Action::UP), (4, Action::DOWN)]);
        let m1 = MemoryModel::MODEL1;
        let model = NaiveBayesParams::new(m1)
            .fit(std::slice::from_ref(&t), "nb")
            .unwrap();
        let up = 81.0 / 256.0 * 2.0 / 3.0;
        let down = 4.0 / 81.0 / 3.0;
        let d = model.distribution(context_at(&t, m1, 0));
        assert!((d[0] - up / (up + down)).abs() < 1e-12, "{d:?}");
    }

    #[test]
    fn invalid_settings_are_errors() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(NaiveBayesParams::default().alpha(bad).is_err());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            alpha in 0.01f64..5.0,
            keys in prop::collection::vec(any::<u64>(), 8),
        ) {
            let model = NaiveBayesParams::new(memory).encoding(encoding).alpha(alpha).unwrap()
                .fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
