//! The observation schema: what a perception is made of and which actions there are.
//!
//! A schema names the perception features, each categorical with its own list of values, and the
//! actions. A [`Perception`] is the mixed-radix code of one value per feature, the first feature the
//! most significant digit, so the thesis's sensor (`up, down, left, right` in `{0, 1}`) codes
//! `8*up + 4*down + 2*left + right` exactly as the spec says. An [`Action`] is the index of its name.
//!
//! Two codes past the last, [`Schema::unknown`], is the "unknown" perception (the one just past the
//! last is the contexts' "before the start of the trace"): a test trace with a value
//! the training schema never listed reads as that one symbol, which every learner treats as a context
//! it has not seen (it backs off, or falls back to its prior), instead of failing or dropping the row.

use super::{Action, Perception};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::sync::Arc;

/// The most actions a schema may have. Distributions over actions are fixed arrays of this size
/// ([`crate::agents::ActionDist`]), so that a policy's answer needs no allocation; 16 covers the
/// thesis (5), the usual discrete-control sets and Atari's full set minus two.
pub const MAX_ACTIONS: usize = 16;
// `Action::index` masks by `MAX_ACTIONS - 1`.
const _: () = assert!(MAX_ACTIONS.is_power_of_two());

/// The most perception codes a schema may have: two less than `u32::MAX`, keeping room for the
/// context padding and the unknown perception in a `u32`-wide field.
pub const MAX_PERCEPTIONS: u64 = u32::MAX as u64 - 2;

/// One perception feature: a name and its values, in code order.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Feature {
    pub name: String,
    pub values: Vec<String>,
}

impl Feature {
    pub fn new(name: impl Into<String>, values: &[&str]) -> Feature {
        Feature {
            name: name.into(),
            values: values.iter().map(|v| (*v).to_owned()).collect(),
        }
    }

    /// The code of a value, if the feature lists it.
    pub fn value_code(&self, value: &str) -> Option<u32> {
        self.values
            .iter()
            .position(|v| v == value)
            .map(|i| i as u32)
    }
}

/// The perception features and actions of one kind of observation (see the module docs).
///
/// Build one with [`Schema::new`] (checked), read it from TOML with [`Schema::from_toml`], or take a
/// built-in sensor's ([`Schema::bits4`], or [`super::Sensor::schema`]).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize)]
pub struct Schema {
    name: String,
    features: Vec<Feature>,
    actions: Vec<String>,
    #[serde(skip)]
    radices: Vec<u32>,
    #[serde(skip)]
    perception_count: u32,
}

/// The serde form, checked by [`Schema::new`] on the way in.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SchemaFields {
    #[serde(default)]
    name: Option<String>,
    features: Vec<Feature>,
    actions: Vec<String>,
}

impl<'de> Deserialize<'de> for Schema {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Schema, D::Error> {
        let f = SchemaFields::deserialize(d)?;
        Schema::new(
            f.name.unwrap_or_else(|| "custom".into()),
            f.features,
            f.actions,
        )
        .map_err(serde::de::Error::custom)
    }
}

impl Default for Schema {
    /// The thesis's sensor.
    fn default() -> Schema {
        Schema::bits4()
    }
}

/// Column names a trace file uses for positions (`row`, `col`), poses (`x`, `y`, `heading`) and
/// labels, never for features.
pub const RESERVED_COLUMNS: [&str; 11] = [
    "step",
    "episode",
    "action",
    "row",
    "col",
    "x",
    "y",
    "heading",
    "strategy",
    "map",
    "behaviour",
];

impl Schema {
    /// A schema from its parts. Fails when there is no feature or no action, a feature has no
    /// value, a name repeats or is reserved, there are more than [`MAX_ACTIONS`] actions, or the
    /// features have more than [`MAX_PERCEPTIONS`] combinations.
    pub fn new(
        name: impl Into<String>,
        features: Vec<Feature>,
        actions: Vec<String>,
    ) -> Result<Schema> {
        let name = name.into();
        let bad = |what: String| Error::Invalid(format!("schema '{name}': {what}"));
        if features.is_empty() {
            return Err(bad("no perception feature: expected at least one".into()));
        }
        if actions.is_empty() || actions.len() > MAX_ACTIONS {
            return Err(bad(format!(
                "{} actions: expected 1 to {MAX_ACTIONS}",
                actions.len()
            )));
        }
        let mut seen = std::collections::BTreeSet::new();
        for f in &features {
            if f.name.is_empty() || RESERVED_COLUMNS.contains(&f.name.as_str()) {
                return Err(bad(format!(
                    "feature name '{}' is empty or reserved (reserved: {})",
                    f.name,
                    RESERVED_COLUMNS.join(", ")
                )));
            }
            if !seen.insert(f.name.as_str()) {
                return Err(bad(format!("feature '{}' is listed twice", f.name)));
            }
            if f.values.is_empty() {
                return Err(bad(format!("feature '{}' has no value", f.name)));
            }
            let mut values = std::collections::BTreeSet::new();
            if let Some(v) = f.values.iter().find(|v| !values.insert(v.as_str())) {
                return Err(bad(format!("feature '{}' lists value '{v}' twice", f.name)));
            }
        }
        let mut names = std::collections::BTreeSet::new();
        if let Some(a) = actions
            .iter()
            .find(|a| a.is_empty() || !names.insert(a.as_str()))
        {
            return Err(bad(format!("action '{a}' is empty or listed twice")));
        }
        let mut count: u64 = 1;
        for f in &features {
            count = count.saturating_mul(f.values.len() as u64);
        }
        if count > MAX_PERCEPTIONS {
            return Err(bad(format!(
                "the features have {count} combinations; at most {MAX_PERCEPTIONS} (use fewer \
                 features or fewer values)"
            )));
        }
        let radices = features.iter().map(|f| f.values.len() as u32).collect();
        Ok(Schema {
            name,
            features,
            actions,
            radices,
            perception_count: count as u32,
        })
    }

    /// The thesis's sensor: four obstacle bits `up, down, left, right` and the five grid actions.
    pub fn bits4() -> Schema {
        let bit = |n: &str| Feature::new(n, &["0", "1"]);
        Schema::new(
            "bits4",
            vec![bit("up"), bit("down"), bit("left"), bit("right")],
            Action::GRID.iter().map(|a| a.name().to_owned()).collect(),
        )
        .expect("the thesis's schema is valid")
    }

    /// The thesis's schema, one shared copy: traces and models of the thesis's sensor point at it.
    pub fn shared_bits4() -> Arc<Schema> {
        static BITS4: std::sync::OnceLock<Arc<Schema>> = std::sync::OnceLock::new();
        BITS4.get_or_init(|| Arc::new(Schema::bits4())).clone()
    }

    /// A schema from TOML (`name`, `actions = [...]`, `[[features]] name, values`).
    pub fn from_toml(text: &str, file: &str) -> Result<Schema> {
        toml::from_str(text).map_err(|e| Error::in_file(file, format!("bad schema: {e}")))
    }

    /// Reads a schema file (TOML).
    pub fn read(path: &std::path::Path) -> Result<Schema> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Schema::from_toml(&text, &path.display().to_string())
    }

    /// The schema as TOML, as [`Schema::from_toml`] reads it.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a schema serialises")
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same schema under another name.
    pub fn with_name(mut self, name: impl Into<String>) -> Schema {
        self.name = name.into();
        self
    }

    pub fn features(&self) -> &[Feature] {
        &self.features
    }

    /// The action names, in code order.
    pub fn action_names(&self) -> &[String] {
        &self.actions
    }

    /// `|Y|`, the number of actions.
    pub fn action_count(&self) -> usize {
        self.actions.len()
    }

    /// The actions, in code order.
    pub fn actions(&self) -> impl Iterator<Item = Action> + use<> {
        (0..self.actions.len() as u8).map(Action::new)
    }

    /// `|X|`, the number of perception codes (the unknown perception not counted).
    pub fn perception_count(&self) -> u32 {
        self.perception_count
    }

    /// The unknown perception: a value outside some feature's list. Its code is `|X| + 1`; `|X|` is
    /// the padding of contexts ("before the start"), so the thesis's codes 0..16 keep their meaning.
    pub fn unknown(&self) -> Perception {
        Perception::new(self.perception_count + 1)
    }

    /// Whether this is the thesis's sensor (names, values and actions, whatever the schema's name).
    pub fn is_bits4(&self) -> bool {
        let b = Schema::bits4();
        self.features == b.features && self.actions == b.actions
    }

    /// The perception of one value code per feature; the unknown perception when a code is out of
    /// its feature's range or the count of codes is not the feature count.
    pub fn encode(&self, codes: &[u32]) -> Perception {
        if codes.len() != self.radices.len() {
            return self.unknown();
        }
        let mut code = 0u32;
        for (&c, &r) in codes.iter().zip(&self.radices) {
            if c >= r {
                return self.unknown();
            }
            code = code * r + c;
        }
        Perception::new(code)
    }

    /// The value code of each feature, first feature first; `None` for the unknown perception (or
    /// any code outside the schema).
    pub fn decode(&self, x: Perception) -> Option<Vec<u32>> {
        let mut code = x.code();
        if code >= self.perception_count {
            return None;
        }
        let mut out = vec![0; self.radices.len()];
        for (slot, &r) in out.iter_mut().zip(&self.radices).rev() {
            *slot = code % r;
            code /= r;
        }
        Some(out)
    }

    /// The action of a name, if the schema lists it.
    pub fn action(&self, name: &str) -> Option<Action> {
        self.actions
            .iter()
            .position(|a| a == name)
            .map(|i| Action::new(i as u8))
    }

    /// The name of an action; `?` for a code outside the schema.
    pub fn action_name(&self, a: Action) -> &str {
        self.actions.get(a.index()).map_or("?", String::as_str)
    }

    /// A perception as text: the thesis's `1010` for `bits4`, else `name=value` pairs.
    pub fn perception_text(&self, x: Perception) -> String {
        let Some(codes) = self.decode(x) else {
            return "unknown".into();
        };
        if self.is_bits4() {
            return codes.iter().map(|c| c.to_string()).collect();
        }
        let parts: Vec<String> = self
            .features
            .iter()
            .zip(codes)
            .map(|(f, c)| format!("{}={}", f.name, f.values[c as usize]))
            .collect();
        parts.join(",")
    }

    /// Whether a trace of schema `other` can be read by a model of this schema, and if not, what
    /// differs, in words a user can act on.
    pub fn difference(&self, other: &Schema) -> Option<String> {
        if self.features == other.features && self.actions == other.actions {
            return None;
        }
        let names = |s: &Schema| {
            s.features
                .iter()
                .map(|f| f.name.clone())
                .collect::<Vec<_>>()
        };
        let (mine, theirs) = (names(self), names(other));
        let missing: Vec<_> = mine.iter().filter(|n| !theirs.contains(n)).collect();
        let extra: Vec<_> = theirs.iter().filter(|n| !mine.contains(n)).collect();
        let mut parts = Vec::new();
        if !missing.is_empty() {
            parts.push(format!(
                "lacks feature{} {}",
                plural(missing.len()),
                quoted(&missing)
            ));
        }
        if !extra.is_empty() {
            parts.push(format!(
                "has feature{} {} the model does not know",
                plural(extra.len()),
                quoted(&extra)
            ));
        }
        if missing.is_empty() && extra.is_empty() && mine != theirs {
            parts.push(format!(
                "orders its features {} instead of {}",
                theirs.join(","),
                mine.join(",")
            ));
        }
        for f in &self.features {
            if let Some(g) = other.features.iter().find(|g| g.name == f.name)
                && g.values != f.values
            {
                parts.push(format!(
                    "feature '{}' has values [{}] instead of [{}]",
                    f.name,
                    g.values.join(", "),
                    f.values.join(", ")
                ));
            }
        }
        if self.actions != other.actions {
            parts.push(format!(
                "has actions [{}] instead of [{}]",
                other.actions.join(", "),
                self.actions.join(", ")
            ));
        }
        Some(format!(
            "the trace's schema '{}' differs from the model's '{}': it {}",
            other.name,
            self.name,
            parts.join("; ")
        ))
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

fn quoted(names: &[&String]) -> String {
    let q: Vec<String> = names.iter().map(|n| format!("'{n}'")).collect();
    q.join(", ")
}

impl fmt::Display for Schema {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let features: Vec<String> = self
            .features
            .iter()
            .map(|f| format!("{}{{{}}}", f.name, f.values.join(",")))
            .collect();
        write!(
            f,
            "{}: {} -> {}",
            self.name,
            features.join(" "),
            self.actions.join("|")
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn foreign() -> Schema {
        Schema::new(
            "robot",
            vec![
                Feature::new("bump", &["no", "yes"]),
                Feature::new("cliff", &["no", "yes"]),
                Feature::new("dirt", &["none", "some", "lots"]),
            ],
            vec!["fwd".into(), "turn_l".into(), "turn_r".into()],
        )
        .unwrap()
    }

    #[test]
    fn bits4_codes_are_the_spec_codes() {
        let s = Schema::bits4();
        assert_eq!(s.perception_count(), 16);
        assert_eq!(s.encode(&[1, 0, 1, 0]).code(), 10);
        assert_eq!(s.encode(&[0, 0, 0, 1]).code(), 1);
        assert_eq!(s.decode(Perception::new(13)), Some(vec![1, 1, 0, 1]));
        assert_eq!(s.perception_text(Perception::new(10)), "1010");
        assert_eq!(s.action("stand"), Some(Action::STAND));
        assert!(s.is_bits4());
        assert_eq!(s.unknown().code(), 17);
    }

    #[test]
    fn mixed_radix_by_hand() {
        let s = foreign();
        assert_eq!(s.perception_count(), 12);
        // bump=yes (1), cliff=no (0), dirt=lots (2): (1*2 + 0)*3 + 2 = 8.
        assert_eq!(s.encode(&[1, 0, 2]).code(), 8);
        assert_eq!(s.decode(Perception::new(8)), Some(vec![1, 0, 2]));
        assert_eq!(s.encode(&[0, 0, 3]), s.unknown());
        assert_eq!(s.decode(s.unknown()), None);
        assert_eq!(
            s.perception_text(Perception::new(8)),
            "bump=yes,cliff=no,dirt=lots"
        );
        for code in 0..12 {
            let p = Perception::new(code);
            assert_eq!(s.encode(&s.decode(p).unwrap()), p);
        }
    }

    #[test]
    fn toml_round_trip_and_checks() {
        let s = foreign();
        let back = Schema::from_toml(&s.to_toml(), "<mem>").unwrap();
        assert_eq!(back, s);
        let text = "actions = [\"a\"]\n[[features]]\nname = \"f\"\nvalues = []\n";
        let err = Schema::from_toml(text, "s.toml").unwrap_err().to_string();
        assert!(
            err.contains("s.toml") && err.contains("has no value"),
            "{err}"
        );
        let dup = "actions = [\"a\", \"a\"]\n[[features]]\nname = \"f\"\nvalues = [\"0\"]\n";
        let err = Schema::from_toml(dup, "s.toml").unwrap_err().to_string();
        assert!(err.contains("listed twice"), "{err}");
        for name in ["step", "heading"] {
            let reserved = Schema::new("r", vec![Feature::new(name, &["0"])], vec!["a".into()]);
            assert!(
                reserved.unwrap_err().to_string().contains("reserved"),
                "{name}"
            );
        }
        let many = vec![Feature::new("f", &["0", "1"]); 1];
        let acts = (0..=MAX_ACTIONS).map(|i| format!("a{i}")).collect();
        assert!(Schema::new("m", many, acts).is_err());
        let wide: Vec<Feature> = (0..40)
            .map(|i| Feature::new(format!("f{i}"), &["0", "1"]))
            .collect();
        let err = Schema::new("w", wide, vec!["a".into()])
            .unwrap_err()
            .to_string();
        assert!(err.contains("combinations"), "{err}");
    }

    #[test]
    fn differences_are_named() {
        let s = foreign();
        assert_eq!(s.difference(&s.clone().with_name("other")), None);
        let b = Schema::bits4();
        let d = s.difference(&b).unwrap();
        assert!(d.contains("lacks features 'bump', 'cliff', 'dirt'"), "{d}");
        assert!(d.contains("'up'") && d.contains("actions"), "{d}");
        let mut f = s.features().to_vec();
        f[2].values.push("wet".into());
        let t = Schema::new("t", f, s.action_names().to_vec()).unwrap();
        let d = s.difference(&t).unwrap();
        assert!(
            d.contains("feature 'dirt' has values [none, some, lots, wet]"),
            "{d}"
        );
    }
}
