//! `pnn`: Specht's probabilistic neural network (thesis ref. [2] and Figure 2: input, pattern,
//! summation and decision layers).
//!
//! Every training row is a pattern unit with a Gaussian (Parzen window) kernel of width `sigma`:
//! `K(x, x_i) = exp(-|x - x_i|^2 / (2 sigma^2))`. The summation unit of action `c` estimates the
//! class density `f_c(x) = (1/n_c) sum_{i in c} K(x, x_i)` and the decision weighs it by the prior
//! `n_c / n`, so the score is `(1/n) sum_{i in c} K(x, x_i)`; the distribution is the normalised
//! scores. Default `sigma = 0.5`: on one-hot features the nearest other context is at squared
//! distance 1 (one perception bit) and gets weight `e^-2 ~ 0.14` of an exact match.
//!
//! KNIME ships the DDA variant (Berthold and Diamond's dynamic decay adjustment, which grows radial
//! basis prototypes with per-prototype radii and two thresholds). We built Specht's original
//! because it is the network of the thesis's Figure 2, it has a closed form with one parameter
//! and no training order, so weighted distinct rows give exactly the scores of the repeated rows.
//! Kernels are computed relative to the nearest training row (a common factor that cancels when
//! normalising) so that a query far from all rows, or a small sigma, cannot underflow to 0/0.

use crate::agents::{ActionDist, MemoryModel};
use crate::error::Result;
use crate::learn::features::{
    Classifier, ClassifierModel, Dataset, Encoding, RowIndex, check_rows, normalise, positive,
};
use serde::{Deserialize, Serialize};

/// Settings of the probabilistic neural network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PnnParams {
    /// Memory model of the features (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// Feature encoding (default one-hot; set per run, not a setting).
    #[serde(skip)]
    pub encoding: Encoding,
    /// Kernel width (default 0.5, > 0).
    pub sigma: f64,
}

impl Default for PnnParams {
    fn default() -> Self {
        PnnParams::new(MemoryModel::MODEL3)
    }
}

impl PnnParams {
    pub fn new(memory: MemoryModel) -> Self {
        PnnParams {
            memory,
            encoding: Encoding::OneHot,
            sigma: 0.5,
        }
    }

    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    /// A finite number > 0.
    pub fn sigma(mut self, sigma: f64) -> Result<Self> {
        self.sigma = sigma;
        self.check()?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        positive("pnn: sigma", self.sigma)?;
        Ok(())
    }
}

/// The pattern units: distinct training rows with their per-action counts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Pnn {
    sigma: f64,
    width: usize,
    features: Vec<f64>,
    counts: Vec<Vec<u32>>,
    #[serde(skip)]
    index: RowIndex,
}

impl Pnn {
    /// Kernels of width `sigma` on the rows `features` (row-major, `width` each) with their
    /// per-action `counts`.
    pub fn new(sigma: f64, width: usize, features: Vec<f64>, counts: Vec<Vec<u32>>) -> Pnn {
        Pnn {
            sigma,
            width,
            features,
            counts,
            index: RowIndex::default(),
        }
    }

    pub fn from_dataset(data: &Dataset, sigma: f64) -> Pnn {
        Pnn::new(sigma, data.width(), data.features().to_vec(), data.counts())
    }

    pub fn sigma(&self) -> f64 {
        self.sigma
    }
}

impl Classifier for Pnn {
    fn classify(&self, x: &[f64], out: &mut ActionDist) {
        let distances = self
            .index
            .distances(&self.features, self.width, &self.counts, x);
        let nearest = distances.iter().copied().fold(f64::INFINITY, f64::min);
        let scale = 2.0 * self.sigma * self.sigma;
        *out = [0.0; crate::world::MAX_ACTIONS];
        for (&d, counts) in distances.iter().zip(&self.counts) {
            let k = (-(d - nearest) / scale).exp();
            for (o, &c) in out.iter_mut().zip(counts) {
                *o += k * f64::from(c);
            }
        }
        normalise(out, self.counts[0].len());
    }

    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String> {
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return Err("pnn: sigma must be a finite number > 0".into());
        }
        check_rows(
            "pnn",
            self.width,
            &self.features,
            &self.counts,
            width,
            actions,
        )
    }
}

/// A probabilistic neural network acting as a policy.
pub type PnnModel = ClassifierModel<Pnn>;

super::features::feature_learner!(PnnParams => PnnModel, |p, data| Pnn::from_dataset(data, p.sigma));

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::Policy;
    use crate::learn::Learner;
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::{ctx1, trace};
    use crate::world::Action;
    use proptest::prelude::*;

    #[test]
    fn class_scores_worked_out_by_hand() {
        // Model 1, codes, sigma = 1: rows x=0 up x2, x=2 down x1 (n = 3).
        let t = trace(&[(0, Action::UP), (0, Action::UP), (2, Action::DOWN)]);
        let p = PnnParams::new(MemoryModel::MODEL1).encoding(Encoding::Codes);
        let m = p
            .clone()
            .sigma(1.0)
            .unwrap()
            .fit(std::slice::from_ref(&t), "p")
            .unwrap();
        // x=1: both at d^2 = 1: up (1/3) * 2 e^{-1/2}, down (1/3) * e^{-1/2} -> 2/3, 1/3.
        let d = m.distribution(ctx1(1));
        assert!((d[0] - 2.0 / 3.0).abs() < 1e-12 && (d[1] - 1.0 / 3.0).abs() < 1e-12);
        // x=0: up 2 e^0 = 2, down e^{-4/2} = e^-2.
        let d = m.distribution(ctx1(0));
        let want = 2.0 / (2.0 + (-2.0f64).exp());
        assert!((d[0] - want).abs() < 1e-12, "{d:?}");
        // x=5: up at d^2 25, down at 9: up 2 e^{-12.5}, down e^{-4.5}.
        let d = m.distribution(ctx1(5));
        let (up, down) = (2.0 * (-12.5f64).exp(), (-4.5f64).exp());
        assert!((d[0] - up / (up + down)).abs() < 1e-12, "{d:?}");
        // A tiny sigma would underflow every kernel at x=15 without the shift; the nearest wins.
        let tiny = p.sigma(0.01).unwrap().fit(&[t], "p").unwrap();
        assert_eq!(tiny.distribution(ctx1(15))[..5], [0.0, 1.0, 0.0, 0.0, 0.0]);
        assert_eq!(tiny.distribution(ctx1(1)), m.distribution(ctx1(1)));
    }

    #[test]
    fn invalid_settings_are_errors() {
        for bad in [0.0, -0.5, f64::NAN] {
            assert!(PnnParams::default().sigma(bad).is_err());
        }
        let bad = r#"{"label":"x","memory":{"perceptions":1,"actions":0},"encoding":"codes",
            "classifier":{"sigma":0.0,"width":1,"features":[0.0],"counts":[[1,0,0,0,0]]}}"#;
        assert!(serde_json::from_str::<PnnModel>(bad).is_err());
    }

    #[test]
    fn scores_on_a_three_valued_feature_by_hand() {
        use crate::learn::features::tests::{close, foreign_ctx, foreign_data};
        // sigma = 1: K = exp(-d^2 / 2). Query (yes, lots) = [1, 0, 0, 1]: (no, none) fwd x2 at
        // d^2 = 3, (yes, some) fwd x1 at 2, (no, lots) turn_l x2 at 1, itself turn_r x1 at 0.
        let m = PnnParams::new(MemoryModel::MODEL1)
            .sigma(1.0)
            .unwrap()
            .fit(&foreign_data(), "robot")
            .unwrap();
        let f = 2.0 * (-1.5f64).exp() + (-1.0f64).exp();
        let l = 2.0 * (-0.5f64).exp();
        let z = f + l + 1.0;
        close(
            m.distribution(foreign_ctx(Some((1, 2)))),
            [f / z, l / z, 1.0 / z],
        );
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            sigma in 0.05f64..3.0,
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            let model = PnnParams::new(memory).encoding(encoding).sigma(sigma).unwrap()
                .fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
