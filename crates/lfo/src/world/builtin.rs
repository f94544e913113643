//! The six training maps of the thesis (Section 4.1, Figure 4), drawn by us from its descriptions.
//! They are data: text map files under `maps/`, compiled into the binary.

use super::{Map, read_map_str};
use crate::error::{Error, Result};

/// Name and text of each training map, in the thesis's order.
pub const TRAINING_MAPS: [(&str, &str); 6] = [
    ("empty", include_str!("../../../../maps/empty.txt")),
    (
        "messy_room",
        include_str!("../../../../maps/messy_room.txt"),
    ),
    ("office", include_str!("../../../../maps/office.txt")),
    ("passage", include_str!("../../../../maps/passage.txt")),
    ("museum", include_str!("../../../../maps/museum.txt")),
    ("maze", include_str!("../../../../maps/maze.txt")),
];

/// A built-in training map by name.
pub fn training_map(name: &str) -> Result<Map> {
    let (n, text) = TRAINING_MAPS
        .iter()
        .find(|(n, _)| *n == name)
        .ok_or_else(|| {
            let names: Vec<_> = TRAINING_MAPS.iter().map(|(n, _)| *n).collect();
            Error::Invalid(format!(
                "unknown map '{name}': expected one of {} or a map file",
                names.join(", ")
            ))
        })?;
    Ok(read_map_str(text, &format!("maps/{n}.txt"))?.with_name(*n))
}

/// All six training maps, in order.
pub fn training_maps() -> Vec<Map> {
    TRAINING_MAPS
        .iter()
        .map(|(n, _)| training_map(n).expect("built-in maps are checked by the tests"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Pos;

    #[test]
    fn every_training_map_is_a_walled_40_by_60_room_reachable_from_1_1() {
        for map in training_maps() {
            assert_eq!((map.rows(), map.cols()), (40, 60), "{}", map.name());
            for r in 0..40 {
                for c in 0..60 {
                    if r == 0 || c == 0 || r == 39 || c == 59 {
                        assert!(
                            map.is_obstacle(Pos::new(r, c)),
                            "{} border at ({r},{c})",
                            map.name()
                        );
                    }
                }
            }
            assert_eq!(map.start().unwrap(), Pos::new(1, 1), "{}", map.name());
            assert!(
                map.is_connected(),
                "{}: a free cell cannot be reached from the start",
                map.name()
            );
        }
    }

    #[test]
    fn unknown_map_names_the_choices() {
        let e = training_map("kitchen").unwrap_err().to_string();
        assert!(e.contains("messy_room"), "{e}");
    }
}
