//! The strategies: the thesis's six (Section 4.2) and any others, as data in one registry. The exact
//! rules are in `docs/strategies.md`.
//!
//! A strategy is written as a [`Rule`] (the actions it picks uniformly among, and its state update)
//! in a module of its own, which also declares its [`StrategyInfo`]: name, title, twin, whether it
//! draws, and how to build it. [`StrategyKind`] is a handle on one such entry, and the registry
//! ([`StrategyKind::all`]) lists every entry once. So adding a strategy is its module, one line in
//! `REGISTRY` below (and the `mod` line that makes the module part of the crate), and its entry in
//! `docs/strategies.md`; nothing else in the crate names strategies one by one, and every experiment,
//! the CLI's `--strategy` and the config's names take the registry's list. Forgetting the registry
//! line fails the build (the entry is dead code, refused by `-D warnings`) and a test (every
//! `StrategyInfo` declared in this folder must be registered); a missing docs entry fails a test too.
//!
//! Why entries are `static` data and the handle is a reference to one, rather than an enum: an enum
//! needs a variant and an arm in every `match` (name, title, twin, build) for each strategy, and a
//! crate that depends on this one cannot add a variant at all. A `&'static` entry is `Copy`, compares
//! by pointer first, and a strategy defined outside the registry (in a test, or in another crate) can
//! still run through every experiment by making a handle of it with [`StrategyKind::new`].

mod crash;
mod drift;
mod roomba;
mod rule;
mod spiral;
mod walk;
mod wall_follow;
mod zigzag;

pub use crash::{Crash, RndCrash};
pub use drift::Drift;
pub use roomba::{Roomba, RoombaMode};
pub(crate) use rule::uniform_below;
pub use rule::{ActionSet, Rule, RuleAgent};
pub use spiral::Spiral;
pub use walk::{RndWalk, Walk};
pub use wall_follow::{Hand, WallFollow};
pub use zigzag::ZigZag;

use super::Strategy;
use crate::error::{Error, Result};
use std::fmt;
use std::hash::{Hash, Hasher};
use std::str::FromStr;

/// Every strategy, the thesis's six first in the thesis's order (Figures 5 to 8 list them so, and
/// experiments lay their tables out in this order). One line per strategy.
static REGISTRY: &[StrategyKind] = &[
    StrategyKind::WALK,
    StrategyKind::RND_WALK,
    StrategyKind::CRASH,
    StrategyKind::RND_CRASH,
    StrategyKind::ZIGZAG,
    StrategyKind::RND_ZIGZAG,
    StrategyKind::SPIRAL,
    StrategyKind::RND_SPIRAL,
    StrategyKind::WALL_FOLLOW,
    StrategyKind::RND_WALL_FOLLOW,
    StrategyKind::ROOMBA,
    StrategyKind::DRIFT,
];

/// How many of the registry's first entries are the thesis's strategies.
const THESIS_COUNT: usize = 6;

/// What the actions of a strategy depend on, in the thesis's terms (Section 2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum BehaviourType {
    /// Type 2: on the current perception `x_t` alone.
    Reactive,
    /// Type 3: also on previous perceptions and actions, or a hidden internal state.
    Planned,
}

impl BehaviourType {
    /// The thesis's number for it: 2 or 3.
    pub fn thesis_type(self) -> u8 {
        match self {
            BehaviourType::Reactive => 2,
            BehaviourType::Planned => 3,
        }
    }
}

/// One strategy, as data. Declared as a `static` in the strategy's module and listed once in the
/// registry.
///
/// The registry's tests hold every registered entry to what the fields promise: names unique, a twin
/// registered and twinned back with the other `stochastic`, a deterministic strategy's every
/// distribution a single action, no move into an obstacle.
pub struct StrategyInfo {
    /// The name in configs, files and the CLI (`rnd_walk`): lower case, unique.
    pub name: &'static str,
    /// The name in tables and figures (the thesis's `Rnd Walk`).
    pub title: &'static str,
    /// Whether it ever draws from its random stream.
    pub stochastic: bool,
    pub behaviour: BehaviourType,
    /// The random version of a deterministic strategy or the other way round, if it has one (the
    /// thesis's findings compare twins).
    pub twin: Option<StrategyKind>,
    /// A fresh agent of the strategy with its random stream seeded by `seed`; usually
    /// `|seed| ENTRY.agent(TheRule::default(), seed)`.
    pub build: fn(seed: u64) -> Box<dyn Strategy>,
}

impl StrategyInfo {
    /// The agent of `rule`, named and flagged as this entry says: the usual body of `build`.
    pub fn agent<R: Rule + 'static>(&'static self, rule: R, seed: u64) -> Box<dyn Strategy> {
        Box::new(RuleAgent::new(self.name, self.stochastic, rule, seed))
    }
}

/// A handle on a strategy's [`StrategyInfo`]: `Copy`, a pointer wide. Two handles are equal when
/// they name the same strategy (names are unique), so a handle made twice of one entry compares equal.
#[derive(Clone, Copy)]
pub struct StrategyKind(&'static StrategyInfo);

impl StrategyKind {
    pub const WALK: StrategyKind = StrategyKind(&walk::WALK);
    pub const RND_WALK: StrategyKind = StrategyKind(&walk::RND_WALK);
    pub const CRASH: StrategyKind = StrategyKind(&crash::CRASH);
    pub const RND_CRASH: StrategyKind = StrategyKind(&crash::RND_CRASH);
    pub const ZIGZAG: StrategyKind = StrategyKind(&zigzag::ZIGZAG);
    pub const RND_ZIGZAG: StrategyKind = StrategyKind(&zigzag::RND_ZIGZAG);
    pub const SPIRAL: StrategyKind = StrategyKind(&spiral::SPIRAL);
    pub const RND_SPIRAL: StrategyKind = StrategyKind(&spiral::RND_SPIRAL);
    pub const WALL_FOLLOW: StrategyKind = StrategyKind(&wall_follow::WALL_FOLLOW);
    pub const RND_WALL_FOLLOW: StrategyKind = StrategyKind(&wall_follow::RND_WALL_FOLLOW);
    pub const ROOMBA: StrategyKind = StrategyKind(&roomba::ROOMBA);
    pub const DRIFT: StrategyKind = StrategyKind(&drift::DRIFT);

    /// A handle on any entry, registered or not (a strategy of a test or of another crate).
    pub const fn new(info: &'static StrategyInfo) -> StrategyKind {
        StrategyKind(info)
    }

    /// Every registered strategy, the thesis's six first in the thesis's order.
    pub fn all() -> &'static [StrategyKind] {
        REGISTRY
    }

    /// The thesis's six, in the thesis's order: what its protocol trains and tests on.
    pub fn thesis() -> &'static [StrategyKind] {
        &REGISTRY[..THESIS_COUNT]
    }

    /// A set of strategies as the CLI and configs spell it: `all` (the registry), `thesis` (its
    /// six), or names separated by commas.
    pub fn parse_list(text: &str) -> Result<Vec<StrategyKind>> {
        match text.trim() {
            "all" => Ok(REGISTRY.to_vec()),
            "thesis" => Ok(StrategyKind::thesis().to_vec()),
            list => list.split(',').map(|name| name.trim().parse()).collect(),
        }
    }

    /// The registered strategy of that name.
    pub fn by_name(name: &str) -> Option<StrategyKind> {
        REGISTRY.iter().copied().find(|k| k.name() == name)
    }

    /// The registered names, in registry order.
    pub fn names() -> impl ExactSizeIterator<Item = &'static str> + Clone {
        REGISTRY.iter().map(|k| k.name())
    }

    pub fn info(self) -> &'static StrategyInfo {
        self.0
    }

    pub fn name(self) -> &'static str {
        self.0.name
    }

    /// The thesis's name, for tables.
    pub fn title(self) -> &'static str {
        self.0.title
    }

    pub fn is_stochastic(self) -> bool {
        self.0.stochastic
    }

    pub fn behaviour(self) -> BehaviourType {
        self.0.behaviour
    }

    /// The thesis's behaviour type: 2 (reactive, depends on `x_t`) or 3 (planned).
    pub fn thesis_type(self) -> u8 {
        self.0.behaviour.thesis_type()
    }

    /// The strategy's deterministic or random twin, if it has one.
    pub fn twin(self) -> Option<StrategyKind> {
        self.0.twin
    }

    /// A boxed agent of this strategy, seeded.
    pub fn build(self, seed: u64) -> Box<dyn Strategy> {
        (self.0.build)(seed)
    }
}

/// A strategy is a behaviour: its agents are its own, so it can score a trace exactly (the oracle).
impl super::Behaviour for StrategyKind {
    fn label(&self) -> &str {
        self.name()
    }
    fn is_stochastic(&self) -> bool {
        self.0.stochastic
    }
    fn agent(&self, seed: u64) -> Box<dyn Strategy + '_> {
        self.build(seed)
    }
    /// The thesis's strategies read its four bumper bits and take its five actions.
    fn schema(&self) -> std::sync::Arc<crate::world::Schema> {
        crate::world::Schema::shared_bits4()
    }
}

impl PartialEq for StrategyKind {
    fn eq(&self, other: &StrategyKind) -> bool {
        std::ptr::eq(self.0, other.0) || self.0.name == other.0.name
    }
}

impl Eq for StrategyKind {}

impl Hash for StrategyKind {
    fn hash<H: Hasher>(&self, state: &mut H) {
        self.0.name.hash(state)
    }
}

impl fmt::Debug for StrategyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_tuple("StrategyKind").field(&self.0.name).finish()
    }
}

impl fmt::Display for StrategyKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for StrategyKind {
    type Err = Error;

    fn from_str(s: &str) -> Result<Self> {
        StrategyKind::by_name(s).ok_or_else(|| {
            Error::Invalid(format!(
                "unknown strategy '{s}': expected one of {}",
                StrategyKind::names().collect::<Vec<_>>().join(", ")
            ))
        })
    }
}

/// By name, as configs and files spell it.
impl serde::Serialize for StrategyKind {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        serializer.serialize_str(self.name())
    }
}

/// By name, from the registry; an unknown name is an error that lists the registered ones.
impl<'de> serde::Deserialize<'de> for StrategyKind {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> std::result::Result<Self, D::Error> {
        let name = <std::borrow::Cow<'de, str>>::deserialize(deserializer)?;
        name.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn the_thesis_six_come_first_in_the_thesis_order() {
        let titles: Vec<_> = StrategyKind::all()
            .iter()
            .take(6)
            .map(|k| k.title())
            .collect();
        assert_eq!(
            titles,
            [
                "Walk",
                "Rnd Walk",
                "Crash",
                "Rnd Crash",
                "ZigZag",
                "Rnd ZigZag"
            ]
        );
    }

    #[test]
    fn names_are_unique_and_parse_back() {
        let mut seen = HashSet::new();
        for &k in StrategyKind::all() {
            assert!(seen.insert(k.name()), "{k} registered twice");
            assert!(
                k.name()
                    .bytes()
                    .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'_'),
                "{k}: a name is lower case, digits and underscores"
            );
            assert_eq!(k.name().parse::<StrategyKind>().unwrap(), k);
            assert_eq!(StrategyKind::by_name(k.name()), Some(k));
        }
        assert_eq!(StrategyKind::names().len(), StrategyKind::all().len());
        let err = "jump".parse::<StrategyKind>().unwrap_err().to_string();
        for name in StrategyKind::names() {
            assert!(err.contains(name), "{err}");
        }
    }

    #[test]
    fn twins_are_registered_symmetric_and_differ_in_randomness() {
        for &k in StrategyKind::all() {
            if let Some(twin) = k.twin() {
                assert!(
                    StrategyKind::all().contains(&twin),
                    "{k}'s twin {twin} is not registered"
                );
                assert_eq!(twin.twin(), Some(k), "{k} -> {twin} is not twinned back");
                assert_ne!(k.is_stochastic(), twin.is_stochastic(), "{k} and {twin}");
            }
        }
        assert_eq!(StrategyKind::CRASH.twin(), Some(StrategyKind::RND_CRASH));
    }

    #[test]
    fn built_agents_carry_the_entry_name_and_randomness() {
        for &k in StrategyKind::all() {
            let agent = k.build(1);
            assert_eq!(agent.name(), k.name());
            assert_eq!(agent.is_stochastic(), k.is_stochastic());
        }
    }

    #[test]
    fn handles_compare_by_strategy() {
        assert_eq!(StrategyKind::new(&walk::WALK), StrategyKind::WALK);
        assert_ne!(StrategyKind::WALK, StrategyKind::RND_WALK);
        let set: HashSet<StrategyKind> = StrategyKind::all().iter().copied().collect();
        assert_eq!(set.len(), StrategyKind::all().len());
        assert_eq!(
            format!("{:?}", StrategyKind::RND_ZIGZAG),
            "StrategyKind(\"rnd_zigzag\")"
        );
    }

    #[test]
    fn serde_by_name() {
        let json = serde_json::to_string(&StrategyKind::all()).unwrap();
        assert!(json.starts_with(r#"["walk","rnd_walk","#), "{json}");
        let back: Vec<StrategyKind> = serde_json::from_str(&json).unwrap();
        assert_eq!(back, StrategyKind::all());
        let err = serde_json::from_str::<StrategyKind>(r#""jump""#)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("unknown strategy 'jump'") && err.contains("rnd_zigzag"),
            "{err}"
        );
    }

    /// Every `StrategyInfo` declared in this folder is in the registry: a new strategy's module
    /// without its registry line fails here (and as dead code under `-D warnings`).
    #[test]
    fn every_strategy_declared_in_this_folder_is_registered() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/src/agents/strategies");
        let mut declared = Vec::new();
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            // An entry is a `static` item of type `StrategyInfo`; its first `name:` field names it.
            let mut lines = text.lines();
            while let Some(line) = lines.next() {
                let item = line.strip_prefix("pub ").unwrap_or(line);
                if !(item.starts_with("static ") && item.contains(": StrategyInfo =")) {
                    continue;
                }
                let name = lines
                    .by_ref()
                    .find_map(|l| l.trim().strip_prefix("name: \"")?.split_once('"'))
                    .map(|(name, _)| name)
                    .unwrap_or_else(|| panic!("{}: an entry without a name", path.display()));
                declared.push(name.to_owned());
            }
        }
        assert!(declared.len() >= 6, "found only {declared:?}");
        for name in &declared {
            assert!(
                StrategyKind::by_name(name).is_some(),
                "strategy '{name}' is declared in {dir} but missing from REGISTRY"
            );
        }
        assert_eq!(declared.len(), StrategyKind::all().len(), "{declared:?}");
    }
}
