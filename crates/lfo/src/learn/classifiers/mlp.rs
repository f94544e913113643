//! `rprop`: a multilayer perceptron trained with resilient backpropagation (KNIME's RProp MLP
//! Learner: one hidden layer of 10 neurons, 100 iterations).
//!
//! The network has one sigmoid hidden layer and a softmax output per action of the schema, trained on the cross-entropy
//! of the observed actions. KNIME uses sigmoid outputs with squared error; we chose softmax so the
//! outputs already form the distribution a [`Policy`](crate::agents::Policy) must give, and because
//! cross-entropy is the loss whose minimum is the actions' frequencies in each context. Inputs are
//! the encoded features, codes scaled to `[0, 1]` by their largest value (KNIME workflows put a
//! Normalizer before this node), bits as they are.
//!
//! Training is full-batch iRprop- (Igel and Husken 2000): each weight has its own step, grown by
//! `eta+ = 1.2` while its gradient keeps its sign and cut by `eta- = 0.5` (and the gradient
//! forgotten for one iteration) when the sign flips, within `[1e-6, 50]`, starting at 0.1; a weight
//! moves by its step against the sign of its gradient. Only signs of full-batch gradients matter,
//! and the gradient of weighted distinct rows is exactly that of the repeated rows. Initial weights
//! are uniform in `[-0.5, 0.5]` from a `ChaCha8Rng` seeded by `seed`.
//!
//! On separable data cross-entropy has no minimum: the weights grow without bound, RProp's steps
//! grow with them (up to 50), and a late step can throw the network far off (we saw the XOR loss
//! go from 0.0 to 2000 at iteration 96). So training returns the weights of the lowest training
//! loss met in its iterations, not merely the last ones; KNIME's bounded squared error on sigmoid
//! outputs does not need this.

use crate::agents::{ActionDist, MemoryModel};
use crate::error::{Error, Result};
use crate::learn::Learner;
use crate::learn::features::{
    Classifier, ClassifierModel, Dataset, Encoding, fit_classifier, normalise,
};
use crate::trace::Trace;
use crate::world::MAX_ACTIONS;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The largest hidden layer (the forward pass keeps its activations on the stack).
pub const MAX_HIDDEN: usize = 256;

const ETA_PLUS: f64 = 1.2;
const ETA_MINUS: f64 = 0.5;
const DELTA_0: f64 = 0.1;
const DELTA_MAX: f64 = 50.0;
const DELTA_MIN: f64 = 1e-6;

/// Settings of the RProp MLP learner.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RpropParams {
    /// Memory model of the features (default Model 3; set per run, not a setting).
    #[serde(skip)]
    pub memory: MemoryModel,
    /// Feature encoding (default one-hot; set per run, not a setting).
    #[serde(skip)]
    pub encoding: Encoding,
    /// Neurons in the hidden layer (default 10, KNIME's default; 1..=256).
    pub hidden: usize,
    /// Full-batch training iterations (default 100, KNIME's default; at least 1).
    pub iterations: u32,
    /// Seed of the initial weights (default 0; set per run, not a setting).
    #[serde(skip)]
    pub seed: u64,
}

impl Default for RpropParams {
    fn default() -> Self {
        RpropParams::new(MemoryModel::MODEL3)
    }
}

impl RpropParams {
    pub fn new(memory: MemoryModel) -> Self {
        RpropParams {
            memory,
            encoding: Encoding::OneHot,
            hidden: 10,
            iterations: 100,
            seed: 0,
        }
    }

    pub fn encoding(mut self, encoding: Encoding) -> Self {
        self.encoding = encoding;
        self
    }

    pub fn seed(mut self, seed: u64) -> Self {
        self.seed = seed;
        self
    }

    /// 1..=256.
    pub fn hidden(mut self, hidden: usize) -> Result<Self> {
        self.hidden = hidden;
        self.check()?;
        Ok(self)
    }

    /// At least 1.
    pub fn iterations(mut self, iterations: u32) -> Result<Self> {
        self.iterations = iterations;
        self.check()?;
        Ok(self)
    }

    pub fn check(&self) -> Result<()> {
        if !(1..=MAX_HIDDEN).contains(&self.hidden) {
            return Err(Error::Invalid(format!(
                "rprop: hidden must be 1..={MAX_HIDDEN} neurons, got {}",
                self.hidden
            )));
        }
        if self.iterations == 0 {
            return Err(Error::Invalid(
                "rprop: iterations must be at least 1".into(),
            ));
        }
        Ok(())
    }
}

/// A trained network. `weights` holds the hidden layer (`hidden` rows of `width` input weights
/// and a bias) and then the output layer (one row of `hidden` weights and a bias per action of
/// the schema: the count of actions is what the weights after the hidden layer make).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub width: usize,
    pub hidden: usize,
    /// Each input is multiplied by its scale before entering the network.
    pub input_scale: Vec<f64>,
    pub weights: Vec<f64>,
}

/// Scales each input to `[0, 1]` by its largest value: codes by their padding, bits by 1.
fn input_scale(data: &Dataset) -> Vec<f64> {
    data.categories()
        .iter()
        .map(|&v| 1.0 / (v - 1) as f64)
        .collect()
}

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

impl Mlp {
    fn weight_count(width: usize, hidden: usize, actions: usize) -> usize {
        hidden * (width + 1) + actions * (hidden + 1)
    }

    /// The number of outputs (the schema's actions), from the weights past the hidden layer.
    #[inline]
    fn outputs(&self) -> usize {
        let hidden_weights = self.hidden * (self.width + 1);
        self.weights.len().saturating_sub(hidden_weights) / (self.hidden + 1)
    }

    /// A network of `actions` outputs with weights uniform in `[-0.5, 0.5]`.
    pub fn random(
        width: usize,
        hidden: usize,
        actions: usize,
        input_scale: Vec<f64>,
        seed: u64,
    ) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let weights = (0..Self::weight_count(width, hidden, actions))
            .map(|_| rng.random_range(-0.5..=0.5))
            .collect();
        Mlp {
            width,
            hidden,
            input_scale,
            weights,
        }
    }

    /// Hidden activations into `h[..hidden]` and output logits into `z`.
    /// Output logits into `z[..outputs]`.
    fn forward(&self, x: &[f64], h: &mut [f64], z: &mut [f64; MAX_ACTIONS]) {
        let (w, n) = (self.width, self.hidden);
        for (j, hj) in h.iter_mut().enumerate().take(n) {
            let row = &self.weights[j * (w + 1)..(j + 1) * (w + 1)];
            let mut s = row[w];
            for i in 0..w {
                s += row[i] * x[i] * self.input_scale[i];
            }
            *hj = sigmoid(s);
        }
        let base = n * (w + 1);
        for (c, zc) in z.iter_mut().enumerate().take(self.outputs()) {
            let row = &self.weights[base + c * (n + 1)..base + (c + 1) * (n + 1)];
            let mut s = row[n];
            for j in 0..n {
                s += row[j] * h[j];
            }
            *zc = s;
        }
    }

    /// The softmax of the first `actions` logits, zeros after them.
    fn softmax(z: &[f64; MAX_ACTIONS], actions: usize) -> ActionDist {
        let z = &z[..actions];
        let top = z.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mut p = [0.0; MAX_ACTIONS];
        for (p, &v) in p.iter_mut().zip(z) {
            *p = (v - top).exp();
        }
        normalise(&mut p, actions);
        p
    }

    /// The cross-entropy of the data (natural log, summed over steps) and its gradient.
    pub fn loss_and_gradient(&self, data: &Dataset) -> (f64, Vec<f64>) {
        let (w, n) = (self.width, self.hidden);
        let base = n * (w + 1);
        let actions = self.outputs();
        let mut grad = vec![0.0; self.weights.len()];
        let mut h = vec![0.0; n];
        let mut loss = 0.0;
        for row in data.rows() {
            let mut z = [0.0; MAX_ACTIONS];
            self.forward(row.features, &mut h, &mut z);
            let p = Self::softmax(&z, actions);
            let total = row.weight() as f64;
            let mut dz = [0.0; MAX_ACTIONS];
            for c in 0..actions {
                let k = f64::from(row.counts[c]);
                if k > 0.0 {
                    loss -= k * p[c].max(f64::MIN_POSITIVE).ln();
                }
                dz[c] = total * p[c] - k;
            }
            for (c, &d) in dz[..actions].iter().enumerate() {
                let off = base + c * (n + 1);
                for (g, &hj) in grad[off..off + n].iter_mut().zip(&h) {
                    *g += d * hj;
                }
                grad[off + n] += d;
            }
            for (j, &hj) in h.iter().enumerate() {
                let back: f64 = (0..actions)
                    .map(|c| dz[c] * self.weights[base + c * (n + 1) + j])
                    .sum();
                let dh = back * hj * (1.0 - hj);
                let off = j * (w + 1);
                for i in 0..w {
                    grad[off + i] += dh * row.features[i] * self.input_scale[i];
                }
                grad[off + w] += dh;
            }
        }
        (loss, grad)
    }

    /// `iterations` full-batch iRprop- steps, keeping the weights of lowest loss seen; returns
    /// the loss before each step and after the last.
    pub fn train(&mut self, data: &Dataset, iterations: u32) -> Vec<f64> {
        let mut delta = vec![DELTA_0; self.weights.len()];
        let mut previous = vec![0.0; self.weights.len()];
        let mut losses = Vec::with_capacity(iterations as usize + 1);
        let mut best = (f64::INFINITY, self.weights.clone());
        for _ in 0..iterations {
            let (loss, grad) = self.loss_and_gradient(data);
            losses.push(loss);
            if loss < best.0 {
                best = (loss, self.weights.clone());
            }
            for (i, &g) in grad.iter().enumerate() {
                let mut g = g;
                let turn = g * previous[i];
                if turn > 0.0 {
                    delta[i] = (delta[i] * ETA_PLUS).min(DELTA_MAX);
                } else if turn < 0.0 {
                    delta[i] = (delta[i] * ETA_MINUS).max(DELTA_MIN);
                    g = 0.0;
                }
                // `signum` of 0.0 is 1.0: a zero gradient must not move the weight.
                if g != 0.0 {
                    self.weights[i] -= g.signum() * delta[i];
                }
                previous[i] = g;
            }
        }
        let last = self.loss_and_gradient(data).0;
        losses.push(last);
        if last.is_nan() || last > best.0 {
            self.weights = best.1;
        }
        losses
    }
}

impl Classifier for Mlp {
    fn classify(&self, x: &[f64], out: &mut ActionDist) {
        let mut h = [0.0; MAX_HIDDEN];
        let mut z = [0.0; MAX_ACTIONS];
        self.forward(x, &mut h, &mut z);
        *out = Self::softmax(&z, self.outputs());
    }

    fn check(&self, width: usize, actions: usize) -> std::result::Result<(), String> {
        if self.width != width {
            return Err(format!(
                "rprop: {} inputs, the encoding has {width}",
                self.width
            ));
        }
        if !(1..=MAX_HIDDEN).contains(&self.hidden) {
            return Err(format!("rprop: hidden must be 1..={MAX_HIDDEN}"));
        }
        if self.input_scale.len() != width {
            return Err(format!(
                "rprop: {} input scales for {width} inputs",
                self.input_scale.len()
            ));
        }
        let want = Self::weight_count(width, self.hidden, actions);
        if self.weights.len() != want {
            return Err(format!(
                "rprop: {} weights, a {width}-{}-{actions} network has {want}",
                self.weights.len(),
                self.hidden
            ));
        }
        if self
            .weights
            .iter()
            .chain(&self.input_scale)
            .any(|v| !v.is_finite())
        {
            return Err("rprop: a weight or scale is not finite".into());
        }
        Ok(())
    }
}

/// An RProp-trained MLP acting as a policy.
pub type MlpModel = ClassifierModel<Mlp>;

impl Learner for RpropParams {
    type Model = MlpModel;

    fn fit(&self, traces: &[Trace], label: &str) -> Result<MlpModel> {
        self.check()?;
        fit_classifier(traces, label, self.memory, self.encoding, |data| {
            let mut mlp = Mlp::random(
                data.width(),
                self.hidden,
                data.actions(),
                input_scale(data),
                self.seed,
            );
            mlp.train(data, self.iterations);
            mlp
        })
    }
}

impl crate::learn::LearnerParams for RpropParams {
    const USES_ENCODING: bool = true;
    const SCORES_TRACES: bool = false;

    fn set_up(&mut self, memory: MemoryModel, encoding: Encoding, seed: u64) {
        self.memory = memory;
        self.encoding = encoding;
        self.seed = seed;
    }

    fn check(&self) -> Result<()> {
        RpropParams::check(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::agents::{ContextWindow, Policy, argmax};
    use crate::learn::features::props::{arb_encoding, arb_memory, arb_traces, check_policy};
    use crate::learn::features::tests::trace;
    use crate::world::Action;
    use crate::world::Perception;
    use proptest::prelude::*;

    /// Left when exactly one of the `up` and `down` bits is set, right otherwise.
    fn xor_label(x: u8) -> Action {
        if ((x >> 3) & 1) ^ ((x >> 2) & 1) == 1 {
            Action::LEFT
        } else {
            Action::RIGHT
        }
    }

    #[test]
    fn learns_xor_of_two_perception_bits() {
        let steps: Vec<(u8, Action)> = (0..64u8).map(|i| (i % 16, xor_label(i % 16))).collect();
        let traces = [trace(&steps)];
        for seed in 0..20 {
            let model = RpropParams::new(MemoryModel::MODEL1)
                .seed(seed)
                .fit(&traces, "xor")
                .unwrap();
            let mut w = ContextWindow::new();
            for x in 0..16u8 {
                w.push_perception(Perception::from_code(x).unwrap());
                let d = model.distribution(MemoryModel::MODEL1.context(&w));
                assert_eq!(argmax(&d), xor_label(x), "seed {seed}, x {x}: {d:?}");
                assert!(d[xor_label(x).index()] > 0.9, "seed {seed}: {d:?}");
            }
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let t = trace(&[
            (3, Action::UP),
            (9, Action::STAND),
            (3, Action::LEFT),
            (12, Action::UP),
            (0, Action::RIGHT),
        ]);
        for encoding in Encoding::ALL {
            let data =
                Dataset::from_traces(std::slice::from_ref(&t), MemoryModel::MODEL3, encoding)
                    .unwrap();
            let mlp = Mlp::random(data.width(), 3, 5, input_scale(&data), 7);
            let (_, grad) = mlp.loss_and_gradient(&data);
            let eps = 1e-6;
            for (i, &analytic) in grad.iter().enumerate() {
                let mut up = mlp.clone();
                up.weights[i] += eps;
                let mut down = mlp.clone();
                down.weights[i] -= eps;
                let numeric =
                    (up.loss_and_gradient(&data).0 - down.loss_and_gradient(&data).0) / (2.0 * eps);
                assert!(
                    (numeric - analytic).abs() < 1e-6 * (1.0 + numeric.abs()),
                    "{encoding} weight {i}: analytic {analytic} numeric {numeric}"
                );
            }
        }
    }

    #[test]
    fn training_lowers_the_loss_and_the_seed_decides() {
        let steps: Vec<(u8, Action)> = (0..40u8).map(|i| (i % 16, xor_label(i % 16))).collect();
        let data =
            Dataset::from_traces(&[trace(&steps)], MemoryModel::MODEL1, Encoding::OneHot).unwrap();
        let mut mlp = Mlp::random(data.width(), 10, 5, vec![1.0; 4], 3);
        let before = mlp.loss_and_gradient(&data).0;
        let losses = mlp.train(&data, 100);
        assert_eq!(losses.len(), 101);
        assert_eq!(losses[0], before);
        let after = mlp.loss_and_gradient(&data).0;
        assert!(after < before / 2.0);
        // The kept weights are the best met, wherever the last step went.
        assert_eq!(after, losses.iter().cloned().fold(f64::INFINITY, f64::min));
        let p = RpropParams::new(MemoryModel::MODEL1).iterations(5).unwrap();
        let t = [trace(&steps)];
        let a = p.clone().seed(1).fit(&t, "a").unwrap();
        assert_eq!(
            a.classifier(),
            p.clone().seed(1).fit(&t, "a").unwrap().classifier()
        );
        assert_ne!(a.classifier(), p.seed(2).fit(&t, "a").unwrap().classifier());
    }

    #[test]
    fn invalid_settings_are_errors() {
        let p = RpropParams::default();
        assert!(p.clone().hidden(0).is_err());
        assert!(p.clone().hidden(MAX_HIDDEN + 1).is_err());
        assert!(p.iterations(0).is_err());
        let model = RpropParams::new(MemoryModel::MODEL1)
            .iterations(2)
            .unwrap()
            .fit(&[trace(&[(1, Action::UP)])], "m")
            .unwrap();
        let mut json: serde_json::Value = serde_json::to_value(&model).unwrap();
        let back: MlpModel = serde_json::from_value(json.clone()).unwrap();
        assert_eq!(back.classifier(), model.classifier());
        json["classifier"]["weights"].as_array_mut().unwrap().pop();
        assert!(serde_json::from_value::<MlpModel>(json).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(24))]
        #[test]
        fn distributions_sum_to_one(
            traces in arb_traces(),
            memory in arb_memory(),
            encoding in arb_encoding(),
            seed in any::<u64>(),
            keys in prop::collection::vec(any::<u128>(), 8),
        ) {
            let model = RpropParams::new(memory).encoding(encoding).seed(seed)
                .iterations(10).unwrap()
                .fit(&traces, "p").unwrap();
            check_policy(&model, &traces, &keys);
        }
    }
}
