//! The continuous world's strategies (`docs/continuous.md`): the thesis's six and the Roomba's
//! behaviours, rotating where the grid's turned.
//!
//! They keep the grid strategies' contract: exact action probabilities, and a state update that
//! looks only at the observed `(x, y)`, so that they follow anyone's trace. What they act on is a
//! [`View`] of the perception: the bumpers and the rays straight ahead and at 90 degrees to each
//! side. Any schema holding those features will do (the default sensor `bump,rays` does); a
//! [`ViewTable`] decodes its perception codes once.

mod rules;

use super::strategies::uniform_below;
use super::{ActionDist, BehaviourType, Strategy};
use crate::error::{Error, Result};
use crate::world::plane::{BUMPERS, Bump, PlaneActions, Rays};
use crate::world::{Action, MAX_ACTIONS, Perception, Schema};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::Arc;

pub use rules::{
    FOLLOW_STEPS, LANE_STEPS, LOST_TURNS, PASS_STEPS, ROOMBA_BOUNCE_STEPS, ROOMBA_FOLLOW_STEPS,
};

/// A ray's reading, as the sensor bins it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Range {
    Near,
    Mid,
    #[default]
    Far,
}

/// What the continuous strategies act on: the bumpers of the last move, and three rays.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct View {
    pub bump: Bump,
    pub front: Range,
    pub left: Range,
    pub right: Range,
}

impl View {
    pub fn bumped(self) -> bool {
        self.bump.any()
    }
}

/// The ray features a [`View`] reads, and which of its fields each fills.
const VIEW_RAYS: [i32; 3] = [0, 90, -90];

/// The [`View`] of every perception code of a schema, decoded once.
#[derive(Debug, Clone)]
pub struct ViewTable {
    views: Vec<View>,
}

impl ViewTable {
    /// The table of `schema`, which must have the features `bump_left, bump_front, bump_right`
    /// (values `0, 1`) and `ray_front, ray_left90, ray_right90` (values `near, mid, far`), in any
    /// order among others.
    pub fn new(schema: &Schema) -> Result<ViewTable> {
        let position = |name: &str, values: &[&str]| {
            schema
                .features()
                .iter()
                .position(|f| f.name == name && f.values == values)
        };
        let bits = ["0", "1"];
        let bumpers: Vec<Option<usize>> = BUMPERS.iter().map(|n| position(n, &bits)).collect();
        let rays: Vec<Option<usize>> = VIEW_RAYS
            .iter()
            .map(|&o| position(&Rays::feature_name(o), &Rays::VALUES))
            .collect();
        let missing: Vec<String> = BUMPERS
            .iter()
            .map(|n| (*n).to_owned())
            .zip(&bumpers)
            .chain(VIEW_RAYS.iter().map(|&o| Rays::feature_name(o)).zip(&rays))
            .filter(|(_, p)| p.is_none())
            .map(|(n, _)| n)
            .collect();
        if !missing.is_empty() {
            return Err(Error::Invalid(format!(
                "the continuous strategies act on the bumpers and the rays ahead and at 90 degrees \
                 each side; schema '{}' lacks {} (record with the sensor bump,rays)",
                schema.name(),
                missing.join(", ")
            )));
        }
        let range = |code: u32| match code {
            0 => Range::Near,
            1 => Range::Mid,
            _ => Range::Far,
        };
        let views = (0..schema.perception_count())
            .map(|code| {
                let values = schema
                    .decode(Perception::new(code))
                    .expect("a code below the count decodes");
                let at = |p: Option<usize>| values[p.expect("checked above")];
                View {
                    bump: Bump {
                        left: at(bumpers[0]) == 1,
                        front: at(bumpers[1]) == 1,
                        right: at(bumpers[2]) == 1,
                    },
                    front: range(at(rays[0])),
                    left: range(at(rays[1])),
                    right: range(at(rays[2])),
                }
            })
            .collect();
        Ok(ViewTable { views })
    }

    /// The view of a perception; a code outside the schema (the unknown perception) is seen as
    /// nothing: no bump, every ray far.
    #[inline]
    pub fn view(&self, x: Perception) -> View {
        self.views
            .get(x.code() as usize)
            .copied()
            .unwrap_or_default()
    }
}

/// A set of actions, as a bit mask over the codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActionMask(u16);

impl ActionMask {
    pub fn only(a: Action) -> ActionMask {
        ActionMask(1 << a.index())
    }

    pub fn of(actions: impl IntoIterator<Item = Action>) -> ActionMask {
        ActionMask(actions.into_iter().fold(0, |m, a| m | 1 << a.index()))
    }

    pub fn contains(self, a: Action) -> bool {
        self.0 & 1 << a.index() != 0
    }

    pub fn len(self) -> u32 {
        self.0.count_ones()
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The `n`-th action of the set in code order (`n < len()`).
    pub fn nth(self, n: u32) -> Action {
        let mut m = self.0;
        for _ in 0..n {
            m &= m - 1;
        }
        Action::new(m.trailing_zeros() as u8)
    }

    /// The uniform distribution over the set.
    pub fn uniform(self) -> ActionDist {
        let mut d = [0.0; MAX_ACTIONS];
        let p = 1.0 / f64::from(self.len());
        for (i, slot) in d.iter_mut().enumerate() {
            if self.0 & 1 << i != 0 {
                *slot = p;
            }
        }
        d
    }
}

/// A continuous strategy's decision rule: the actions it picks among uniformly, and its update.
pub trait PlaneRule: Clone + Send + 'static {
    /// The actions for view `v` in the current state; never empty.
    fn options(&self, v: View) -> ActionMask;
    /// The state update after the observed step: view `v`, action `y`.
    fn update(&mut self, v: View, y: Action);
    /// Back to the initial state.
    fn reset(&mut self);
}

/// A [`PlaneRule`] with its view table and its own random stream: an agent.
#[derive(Debug, Clone)]
pub struct PlaneAgent<R> {
    name: &'static str,
    stochastic: bool,
    rule: R,
    table: Arc<ViewTable>,
    rng: ChaCha8Rng,
}

impl<R: PlaneRule> PlaneAgent<R> {
    pub fn new(
        name: &'static str,
        stochastic: bool,
        rule: R,
        table: Arc<ViewTable>,
        seed: u64,
    ) -> Self {
        PlaneAgent {
            name,
            stochastic,
            rule,
            table,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }
}

impl<R: PlaneRule> Strategy for PlaneAgent<R> {
    fn name(&self) -> &str {
        self.name
    }

    fn reset(&mut self, seed: u64) {
        self.rule.reset();
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    #[inline]
    fn step(&mut self, x: Perception) -> Action {
        let v = self.table.view(x);
        let options = self.rule.options(v);
        debug_assert!(!options.is_empty(), "{}: no action to choose", self.name);
        let n = options.len();
        let a = if n == 1 {
            options.nth(0)
        } else {
            options.nth(uniform_below(&mut self.rng, n))
        };
        self.rule.update(v, a);
        a
    }

    fn action_probs(&self, x: Perception) -> ActionDist {
        self.rule.options(self.table.view(x)).uniform()
    }

    fn observe(&mut self, x: Perception, y: Action) {
        self.rule.update(self.table.view(x), y);
    }

    fn is_stochastic(&self) -> bool {
        self.stochastic
    }
}

/// One continuous strategy, as data (the grid's [`super::StrategyInfo`] for the plane).
pub struct PlaneStrategyInfo {
    /// The name in configs, files and the CLI: the grid strategy's it stands for.
    pub name: &'static str,
    pub title: &'static str,
    pub stochastic: bool,
    pub behaviour: BehaviourType,
    /// The twin's name, if it has one.
    pub twin: Option<&'static str>,
    /// A fresh agent acting on perceptions decoded by `table`, with the world's actions.
    pub build: BuildPlaneAgent,
}

/// How a [`PlaneStrategyInfo`] makes an agent: from the world's actions, the view table of the
/// perceptions it will see, and a seed.
pub type BuildPlaneAgent = fn(&PlaneActions, Arc<ViewTable>, u64) -> Result<Box<dyn Strategy>>;

impl PlaneStrategyInfo {
    /// The agent of `rule`, named and flagged as this entry says.
    pub fn agent<R: PlaneRule>(
        &'static self,
        rule: R,
        table: Arc<ViewTable>,
        seed: u64,
    ) -> Box<dyn Strategy> {
        Box::new(PlaneAgent::new(
            self.name,
            self.stochastic,
            rule,
            table,
            seed,
        ))
    }
}

/// A handle on a continuous strategy's entry.
#[derive(Clone, Copy)]
pub struct PlaneStrategyKind(&'static PlaneStrategyInfo);

impl PlaneStrategyKind {
    /// Every continuous strategy: the thesis's six first, in its order, then the Roomba's.
    pub fn all() -> &'static [PlaneStrategyKind] {
        rules::REGISTRY
    }

    /// The thesis's six.
    pub fn thesis() -> &'static [PlaneStrategyKind] {
        &rules::REGISTRY[..6]
    }

    pub fn by_name(name: &str) -> Result<PlaneStrategyKind> {
        Self::all()
            .iter()
            .copied()
            .find(|k| k.name() == name)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "no continuous strategy '{name}': expected one of {}",
                    Self::all()
                        .iter()
                        .map(|k| k.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ))
            })
    }

    /// A set of strategies as the CLI spells it: `all`, `thesis`, or names separated by commas.
    pub fn parse_list(text: &str) -> Result<Vec<PlaneStrategyKind>> {
        match text.trim() {
            "all" => Ok(Self::all().to_vec()),
            "thesis" => Ok(Self::thesis().to_vec()),
            list => list.split(',').map(|n| Self::by_name(n.trim())).collect(),
        }
    }

    pub fn info(self) -> &'static PlaneStrategyInfo {
        self.0
    }

    pub fn name(self) -> &'static str {
        self.0.name
    }

    pub fn title(self) -> &'static str {
        self.0.title
    }

    pub fn is_stochastic(self) -> bool {
        self.0.stochastic
    }

    /// An agent for perceptions of `schema` (its table decoded here) and its actions.
    pub fn build_for(self, schema: &Schema, seed: u64) -> Result<Box<dyn Strategy>> {
        let actions = PlaneActions::from_names(schema.action_names())?;
        self.build(&actions, Arc::new(ViewTable::new(schema)?), seed)
    }

    /// An agent for perceptions decoded by `table`, with the world's `actions`. Fails when the
    /// strategy needs an angle the actions lack.
    pub fn build(
        self,
        actions: &PlaneActions,
        table: Arc<ViewTable>,
        seed: u64,
    ) -> Result<Box<dyn Strategy>> {
        (self.0.build)(actions, table, seed)
    }
}

impl PartialEq for PlaneStrategyKind {
    fn eq(&self, other: &Self) -> bool {
        self.0.name == other.0.name
    }
}

impl Eq for PlaneStrategyKind {}

impl std::fmt::Debug for PlaneStrategyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0.name)
    }
}

impl std::fmt::Display for PlaneStrategyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.0.name)
    }
}

#[cfg(test)]
mod tests;
