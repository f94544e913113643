//! Checks of config values; each error names the setting's key (`recognition.online_threshold`),
//! what was expected and what was given.

use crate::error::{Error, Result};
use std::fmt::Debug;

fn invalid(key: &str, expected: &str, got: impl Debug) -> Error {
    Error::Invalid(format!("{key}: expected {expected}, got {got:?}"))
}

/// A finite number strictly between 0 and 1.
pub(crate) fn open_unit(key: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 && v < 1.0 {
        Ok(())
    } else {
        Err(invalid(key, "a number strictly between 0 and 1", v))
    }
}

/// A count of at least `min`.
pub(crate) fn at_least(key: &str, v: u64, min: u64) -> Result<()> {
    if v >= min {
        Ok(())
    } else {
        Err(invalid(key, &format!("at least {min}"), v))
    }
}

/// A list with at least one entry and none twice.
pub(crate) fn distinct_non_empty<T: PartialEq + Debug>(key: &str, list: &[T]) -> Result<()> {
    if list.is_empty() {
        return Err(Error::Invalid(format!(
            "{key}: expected at least one entry, got an empty list"
        )));
    }
    for (i, x) in list.iter().enumerate() {
        if list[..i].contains(x) {
            return Err(Error::Invalid(format!(
                "{key}: {x:?} is listed twice (each entry makes its own tables)"
            )));
        }
    }
    Ok(())
}

/// A check done elsewhere (a map, a learner's own parameters), its error prefixed with the key.
pub(crate) fn keyed<T>(key: &str, r: Result<T>) -> Result<()> {
    r.map(|_| ())
        .map_err(|e| Error::Invalid(format!("{key}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_check_names_the_key_and_the_value() {
        assert!(open_unit("t", 0.95).is_ok());
        for bad in [0.0, 1.0, f64::NAN, -0.5, 1.5] {
            assert!(
                open_unit("t", bad)
                    .unwrap_err()
                    .to_string()
                    .starts_with("t: ")
            );
        }
        assert!(at_least("k", 1, 1).is_ok());
        assert_eq!(
            at_least("k", 0, 1).unwrap_err().to_string(),
            "k: expected at least 1, got 0"
        );
        assert!(distinct_non_empty("l", &[1, 2]).is_ok());
        assert!(
            distinct_non_empty::<u8>("l", &[])
                .unwrap_err()
                .to_string()
                .contains("empty")
        );
        assert!(
            distinct_non_empty("l", &[1, 2, 1])
                .unwrap_err()
                .to_string()
                .contains("twice")
        );
    }
}
