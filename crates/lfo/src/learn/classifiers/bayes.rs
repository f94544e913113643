//! `nb`: categorical naive Bayes (KNIME's Naive Bayes Learner on nominal columns).
//!
//! Every feature column is a categorical variable whose categories are its possible values
//! ([`Encoding::categories`]: 2 for a 0/1 column, `|X| + 1` perception or `|Y| + 1` action codes,
//! padding included; 17 and 6 for the thesis's sensor). A value that is no category (the unknown
//! perception's, see [`Encoding`]) is a missing value and gives no evidence either way. The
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
use crate::learn::features::{
    Classifier, ClassifierModel, Dataset, Encoding, normalise, positive, with_action_count,
};
use crate::world::MAX_ACTIONS;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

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
#[serde(from = "NbParts")]
pub struct NaiveBayes {
    /// `ln P(c)` per action of the schema, `-inf` for an action never seen.
    log_prior: Vec<f64>,
    /// One per feature column.
    columns: Vec<NbColumn>,
    /// The columns' log-likelihoods as [`classify`](Classifier::classify) reads them, derived
    /// from `columns` (never stored).
    #[serde(skip)]
    lookup: Lookup,
}

/// The stored part of a [`NaiveBayes`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct NbParts {
    log_prior: Vec<f64>,
    columns: Vec<NbColumn>,
}

impl From<NbParts> for NaiveBayes {
    fn from(p: NbParts) -> NaiveBayes {
        NaiveBayes::new(p.log_prior, p.columns)
    }
}

/// Every column's `ln P(v | c)` of every category in one flat table, `|Y|` numbers a category,
/// when the categories are few (the thesis's 2 of a one-hot column, 17 or 6 of a code): a
/// category is an index, not a search among the seen values, and the columns are one block
/// instead of a vector each. A column of more categories (a rich schema's joint perception code)
/// keeps its seen values only and is searched.
#[derive(Debug, Clone, PartialEq, Default)]
struct Lookup {
    /// Per column, where its rows start in `rows` and its categories, or `None` for a searched
    /// column.
    starts: Vec<Option<(usize, f64)>>,
    rows: Vec<f64>,
}

/// The most categories a column of [`Lookup`] has a row for each.
const MAX_LOOKUP_CATEGORIES: u64 = 1 << 12;

impl Lookup {
    /// A column is tabled only if it is well formed (the model's check refuses the rest, which
    /// must not panic here first).
    fn new(columns: &[NbColumn], actions: usize) -> Lookup {
        let mut lookup = Lookup::default();
        for column in columns {
            if column.shape_error(actions).is_some() || column.categories > MAX_LOOKUP_CATEGORIES {
                lookup.starts.push(None);
                continue;
            }
            lookup
                .starts
                .push(Some((lookup.rows.len(), column.categories as f64)));
            for v in 0..column.categories {
                let row = match column.values.binary_search(&v) {
                    Ok(i) => &column.log_likelihood[i],
                    Err(_) => &column.unseen,
                };
                lookup.rows.extend_from_slice(row);
            }
        }
        lookup
    }
}

/// One column's `ln P(v | c)`, kept for the values seen in training only: a joint perception code
/// of a rich schema has billions of categories, and every value never seen shares one row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NbColumn {
    /// `V_f`: the column's known values are `0..categories`.
    pub categories: u64,
    /// The values seen in training, ascending.
    pub values: Vec<u64>,
    /// `log_likelihood[i][c] = ln P(values[i] | c)`.
    pub log_likelihood: Vec<Vec<f64>>,
    /// `ln P(v | c)` of a known value never seen in training: `ln(alpha / (n_c + alpha V_f))`.
    pub unseen: Vec<f64>,
}

impl NbColumn {
    /// What is wrong with the column's layout, if anything: values not ascending categories with a
    /// row each, or a row (the unseen one included) not `actions` long. The model's check reports
    /// it; [`Lookup`] tables only columns without one.
    fn shape_error(&self, actions: usize) -> Option<String> {
        if self.values.len() != self.log_likelihood.len()
            || !self.values.windows(2).all(|w| w[0] < w[1])
            || self.values.last().is_some_and(|&v| v >= self.categories)
        {
            return Some("its values are not ascending categories, one row each".into());
        }
        let rows = self.log_likelihood.iter().chain([&self.unseen]);
        rows.map(Vec::len)
            .find(|&n| n != actions)
            .map(|n| format!("{n} log-likelihoods a row, the schema has {actions} actions"))
    }
}

/// A feature value as a category of a column of `categories`; `None` for a value that is none
/// (the unknown perception's), which training and classifying both treat as missing.
#[inline]
fn category(value: f64, categories: u64) -> Option<u64> {
    // The round trip through an integer tests wholeness without `fract`, a library call on
    // baseline x86-64 (a NaN or a negative value fails the comparisons).
    let v = value as u64;
    (value >= 0.0 && v as f64 == value && v < categories).then_some(v)
}

impl NaiveBayes {
    pub fn new(log_prior: Vec<f64>, columns: Vec<NbColumn>) -> NaiveBayes {
        let lookup = Lookup::new(&columns, log_prior.len());
        NaiveBayes {
            log_prior,
            columns,
            lookup,
        }
    }

    pub fn log_prior(&self) -> &[f64] {
        &self.log_prior
    }

    pub fn columns(&self) -> &[NbColumn] {
        &self.columns
    }

    pub fn from_dataset(data: &Dataset, alpha: f64) -> NaiveBayes {
        let actions = data.actions();
        let categories = data.categories();
        let totals = data.class_totals();
        let n: u64 = totals.iter().sum();
        let log_prior = totals.iter().map(|&c| (c as f64 / n as f64).ln()).collect();
        let mut counts: Vec<BTreeMap<u64, Vec<f64>>> = vec![BTreeMap::new(); categories.len()];
        for row in data.rows() {
            for ((column, &value), &v) in counts.iter_mut().zip(row.features).zip(&categories) {
                let Some(value) = category(value, v) else {
                    continue;
                };
                let cell = column.entry(value).or_insert_with(|| vec![0.0; actions]);
                for (c, &k) in cell.iter_mut().zip(row.counts) {
                    *c += f64::from(k);
                }
            }
        }
        let columns = counts
            .into_iter()
            .zip(&categories)
            .map(|(column, &categories)| {
                let v = categories as f64;
                let likelihood = |count: f64, c: usize| {
                    let denom = totals[c] as f64 + alpha * v;
                    ((count + alpha) / denom).ln()
                };
                let (values, log_likelihood) = column
                    .into_iter()
                    .map(|(value, cell)| {
                        let l = cell.iter().enumerate().map(|(c, &k)| likelihood(k, c));
                        (value, l.collect())
                    })
                    .unzip();
                NbColumn {
                    categories,
                    values,
                    log_likelihood,
                    unseen: (0..actions).map(|c| likelihood(0.0, c)).collect(),
                }
            })
            .collect();
        NaiveBayes::new(log_prior, columns)
    }

    /// The log-posterior of each action given the features `x`, up to a constant: the log-prior
    /// and each column's log-likelihoods of its value; a value that is no category of its column
    /// (the unknown perception's) is missing and adds nothing. `N` is `|Y|`, a constant so that
    /// the thesis's five actions are five adds a column.
    fn log_posterior<const N: usize>(&self, x: &[f64]) -> [f64; N] {
        // Rows of another length than `N` (a model its check refuses) are skipped, not a panic.
        let mut log_post = self
            .log_prior
            .first_chunk::<N>()
            .copied()
            .unwrap_or([0.0; N]);
        let add = |log_post: &mut [f64; N], row: &[f64]| {
            if let Some(row) = row.first_chunk::<N>() {
                for (p, l) in log_post.iter_mut().zip(row) {
                    *p += l;
                }
            }
        };
        for ((column, start), &value) in self.columns.iter().zip(&self.lookup.starts).zip(x) {
            if let Some((start, categories)) = *start {
                // `category` for a tabled column: below 2^12 the conversions are one
                // instruction each, where `u64`'s take a dozen.
                let v = value as i64;
                if value >= 0.0 && value < categories && v as f64 == value {
                    let row = self.lookup.rows.get(start + v as usize * N..);
                    add(&mut log_post, row.unwrap_or_default());
                }
            } else if let Some(v) = category(value, column.categories) {
                match column.values.binary_search(&v) {
                    Ok(i) => add(&mut log_post, &column.log_likelihood[i]),
                    Err(_) => add(&mut log_post, &column.unseen),
                }
            }
        }
        log_post
    }

    /// [`Classifier::classify`] with `|Y|` a constant `N`, so that the thesis's five actions are
    /// five exponentials and five divisions in a row, not a loop over a slice of unknown length.
    fn classify_n<const N: usize>(&self, x: &[f64], out: &mut ActionDist) {
        let log_post = self.log_posterior::<N>(x);
        // Subtracting the largest log-posterior keeps exp from underflowing on long memories.
        let top = log_post.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        *out = [0.0; MAX_ACTIONS];
        for (o, l) in out.iter_mut().zip(log_post) {
            *o = (l - top).exp();
        }
        normalise(out, N);
    }
}

impl Classifier for NaiveBayes {
    fn classify(&self, x: &[f64], out: &mut ActionDist) {
        with_action_count!(self.log_prior.len(), N => self.classify_n::<N>(x, out))
    }

    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String> {
        if self.columns.len() != width {
            return Err(format!(
                "nb: {} columns, the encoding has {width}",
                self.columns.len()
            ));
        }
        if self.log_prior.len() != actions {
            return Err(format!(
                "nb: {} priors, the schema has {actions} actions",
                self.log_prior.len()
            ));
        }
        if self.log_prior.iter().all(|&p| p == f64::NEG_INFINITY) {
            return Err("nb: every action has prior 0".into());
        }
        if self.log_prior.iter().any(|p| p.is_nan() || *p > 0.0) {
            return Err("nb: a log prior is not a log-probability".into());
        }
        for (f, column) in self.columns.iter().enumerate() {
            if column.categories == 0 {
                return Err(format!("nb: column {f} has no categories"));
            }
            if let Some(e) = column.shape_error(actions) {
                return Err(format!("nb: column {f}: {e}"));
            }
            let rows = column.log_likelihood.iter().chain([&column.unseen]);
            for row in rows {
                if row.iter().any(|l| !l.is_finite() || *l > 0.0) {
                    return Err(format!("nb: column {f} has an invalid log-likelihood"));
                }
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
    use crate::learn::features::Dataset;
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::{context_at, trace};
    use crate::world::Action;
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
    fn posterior_on_a_three_valued_feature_by_hand() {
        use crate::learn::features::tests::{close, foreign_ctx, foreign_data};
        // Priors fwd 3/6, turn_l 2/6, turn_r 1/6; every column two-valued, denominators n_c + 2:
        // 5, 4, 3. Query (yes, lots) = [1, 0, 0, 1]:
        //   fwd:    bump=1 2/5, none=0 2/5, some=0 3/5, lots=1 1/5 -> 1/2 * 12/625 = 6/625
        //   turn_l: 1/4, 3/4, 3/4, 3/4                         -> 1/3 * 27/256 = 9/256
        //   turn_r: 2/3 each                                    -> 1/6 * 16/81 = 8/243
        let model = NaiveBayesParams::new(MemoryModel::MODEL1)
            .fit(&foreign_data(), "robot")
            .unwrap();
        let (f, l, r) = (6.0 / 625.0, 9.0 / 256.0, 8.0 / 243.0);
        let z = f + l + r;
        close(
            model.distribution(foreign_ctx(Some((1, 2)))),
            [f / z, l / z, r / z],
        );
        // The unknown perception is missing in every column: the posterior is the prior.
        close(
            model.distribution(foreign_ctx(None)),
            [0.5, 1.0 / 3.0, 1.0 / 6.0],
        );
        // Codes: one column of 7 categories (6 codes and the padding); code 5 seen once, for
        // turn_r: fwd 1/(3+7), turn_l 1/(2+7), turn_r 2/(1+7).
        let codes = NaiveBayesParams::new(MemoryModel::MODEL1)
            .encoding(Encoding::Codes)
            .fit(&foreign_data(), "robot")
            .unwrap();
        let (f, l, r) = (0.5 / 10.0, 1.0 / 3.0 / 9.0, 1.0 / 6.0 * 2.0 / 8.0);
        let z = f + l + r;
        close(
            codes.distribution(foreign_ctx(Some((1, 2)))),
            [f / z, l / z, r / z],
        );
    }

    #[test]
    fn malformed_columns_are_refused_and_not_tabled() {
        let column = |values: Vec<u64>, log_likelihood: Vec<Vec<f64>>| NbColumn {
            categories: 2,
            values,
            log_likelihood,
            unseen: vec![-1.0, -1.0],
        };
        let model = |c: NbColumn| NaiveBayes::new(vec![-0.5, -1.0], vec![c]);
        let good = model(column(vec![0, 1], vec![vec![-1.0, -2.0], vec![-2.0, -1.0]]));
        assert!(good.check(1, 2).is_ok());
        assert!(good.lookup.starts[0].is_some());
        let short = model(column(vec![0, 1], vec![vec![-1.0, -2.0], vec![-2.0]]));
        let e = short.check(1, 2).unwrap_err();
        assert!(e.contains("column 0: 1 log-likelihoods a row"), "{e}");
        let unsorted = model(column(vec![1, 0], vec![vec![-1.0, -2.0], vec![-2.0, -1.0]]));
        let e = unsorted.check(1, 2).unwrap_err();
        assert!(e.contains("column 0: its values are not ascending"), "{e}");
        // Neither is tabled, and classifying them (which the model's check would prevent) does not
        // panic.
        for bad in [short, unsorted] {
            assert_eq!(bad.lookup.starts, vec![None]);
            let mut out = [0.0; MAX_ACTIONS];
            bad.classify(&[1.0], &mut out);
        }
    }

    #[test]
    fn invalid_settings_are_errors() {
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(NaiveBayesParams::default().alpha(bad).is_err());
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The flat table gives, bit for bit, the posterior the columns' own seen values and
        /// unseen rows give when searched; and a model file reads back with the same table.
        #[test]
        fn the_table_is_the_columns(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            probes in prop::collection::vec(prop::collection::vec(0u8..20, 16), 1..12),
        ) {
            let data = Dataset::from_traces(&traces, memory, encoding).unwrap();
            let tabled = NaiveBayes::from_dataset(&data, 1.0);
            prop_assert!(tabled.lookup.starts.iter().all(Option::is_some));
            let searched = NaiveBayes {
                lookup: Lookup {
                    starts: vec![None; tabled.columns.len()],
                    rows: Vec::new(),
                },
                ..tabled.clone()
            };
            use crate::learn::model_file::ClassifierKind;
            let file = serde_json::to_value(tabled.to_file()).unwrap();
            let stored = NaiveBayes::from_file(serde_json::from_value(file).unwrap());
            prop_assert_eq!(&stored, &tabled);
            let width = tabled.columns.len();
            // Feature values on and off the categories: codes, halves, past the last category.
            let rows = data.rows().map(|r| r.features.to_vec());
            let odd = probes.iter().map(|p| p.iter().take(width).map(|&v| f64::from(v) / 2.0).collect());
            for x in rows.chain(odd) {
                let (mut a, mut b) = ([0.0; MAX_ACTIONS], [0.0; MAX_ACTIONS]);
                tabled.classify(&x, &mut a);
                searched.classify(&x, &mut b);
                prop_assert_eq!(a, b);
            }
        }

        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            alpha in 0.01f64..5.0,
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            let model = NaiveBayesParams::new(memory).encoding(encoding).alpha(alpha).unwrap()
                .fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
