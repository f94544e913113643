//! The simulator's built-in sensors: what a recorded trace shows of the cell the agent is in.
//!
//! The agent always moves by the grid's rule (a move into an obstacle leaves it in place); the sensor
//! only decides what the observation records. `bits4` is the thesis's bumper; `ring8` adds the four
//! diagonal cells; `range3` sees along each direction, the distance to the nearest obstacle binned.

use super::{Action, Feature, Map, Perception, Pos, Schema};
use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A built-in sensor.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Sensor {
    /// `up, down, left, right` obstacle bits (16 codes): the thesis's.
    #[default]
    Bits4,
    /// The four neighbours, then `up_left, up_right, down_left, down_right` (256 codes).
    Ring8,
    /// Per direction `up, down, left, right`, the distance to the nearest obstacle: `1` (the
    /// neighbour), `2-3`, or `4+` (81 codes).
    Range3,
}

impl Sensor {
    /// Every built-in sensor, the thesis's first.
    pub const ALL: [Sensor; 3] = [Sensor::Bits4, Sensor::Ring8, Sensor::Range3];

    pub fn name(self) -> &'static str {
        match self {
            Sensor::Bits4 => "bits4",
            Sensor::Ring8 => "ring8",
            Sensor::Range3 => "range3",
        }
    }

    /// The schema of the traces this sensor records (named after the sensor).
    pub fn schema(self) -> Schema {
        let grid_actions = || Action::GRID.iter().map(|a| a.name().to_owned()).collect();
        let dirs = ["up", "down", "left", "right"];
        match self {
            Sensor::Bits4 => Schema::bits4(),
            Sensor::Ring8 => {
                let names =
                    dirs.iter()
                        .copied()
                        .chain(["up_left", "up_right", "down_left", "down_right"]);
                let features = names.map(|n| Feature::new(n, &["0", "1"])).collect();
                Schema::new("ring8", features, grid_actions()).expect("ring8 is valid")
            }
            Sensor::Range3 => {
                let features = dirs
                    .iter()
                    .map(|n| Feature::new(*n, &["1", "2-3", "4+"]))
                    .collect();
                Schema::new("range3", features, grid_actions()).expect("range3 is valid")
            }
        }
    }

    /// The built-in sensor whose schema this is, if any (compared by features and actions).
    pub fn of_schema(schema: &Schema) -> Option<Sensor> {
        Sensor::ALL.into_iter().find(|s| {
            let own = s.schema();
            own.features() == schema.features() && own.action_names() == schema.action_names()
        })
    }

    /// What an agent at `p` on `map` perceives with this sensor.
    pub fn perceive(self, map: &Map, p: Pos) -> Perception {
        let bits4 = map.perceive(p);
        let (r, c) = (p.row as isize, p.col as isize);
        match self {
            Sensor::Bits4 => bits4,
            Sensor::Ring8 => {
                let diag = [(-1, -1), (-1, 1), (1, -1), (1, 1)]
                    .iter()
                    .fold(0, |acc, &(dr, dc)| {
                        acc << 1 | u32::from(map.is_obstacle_at(r + dr, c + dc))
                    });
                Perception::new(bits4.code() << 4 | diag)
            }
            Sensor::Range3 => {
                let code = Action::MOVES.iter().fold(0, |acc, &a| {
                    let (dr, dc) = a.delta();
                    // The distance to the nearest obstacle along `a`: 1 when the neighbour is one.
                    let mut d = 1;
                    while d < 4 && !map.is_obstacle_at(r + dr * d, c + dc * d) {
                        d += 1;
                    }
                    let bin = match d {
                        1 => 0,
                        2 | 3 => 1,
                        _ => 2,
                    };
                    acc * 3 + bin
                });
                Perception::new(code)
            }
        }
    }

    /// The thesis's bumper reading (`bits4`) contained in this sensor's perception `x`: what the
    /// thesis's strategies act on. Every built-in sensor sees at least the four neighbours, so the
    /// bumper is a function of its perception and a trace of any of them can be followed by the
    /// true strategies without the map.
    pub fn bits4_of(self, x: Perception) -> Perception {
        match self {
            Sensor::Bits4 => x,
            Sensor::Ring8 => Perception::new(x.code() >> 4),
            Sensor::Range3 => {
                // Base-3 digits, `up` most significant; digit 0 is distance 1, a blocked move.
                let mut code = x.code();
                let mut bits = 0;
                for d in 0..4 {
                    bits |= u32::from(code % 3 == 0) << d;
                    code /= 3;
                }
                Perception::new(bits)
            }
        }
    }

    /// This sensor's perception of every cell, indexed like [`Map::index`] (obstacles included, so
    /// that the simulator reads it by cell index as it reads the map's own table).
    pub fn table(self, map: &Map) -> Vec<Perception> {
        (0..map.rows() * map.cols())
            .map(|i| self.perceive(map, map.pos_of(i)))
            .collect()
    }
}

impl fmt::Display for Sensor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Sensor {
    type Err = Error;
    fn from_str(s: &str) -> Result<Sensor> {
        Sensor::ALL
            .into_iter()
            .find(|x| x.name() == s)
            .ok_or_else(|| {
                Error::Invalid(format!(
                    "unknown sensor '{s}': expected one of bits4, ring8, range3"
                ))
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::read_map_str;

    fn room() -> Map {
        // ######
        // #....#
        // #.#..#
        // #....#
        // ######
        read_map_str("######\n#....#\n#.#..#\n#....#\n######\n", "<room>").unwrap()
    }

    #[test]
    fn bits4_is_the_map_perception() {
        let m = room();
        for i in 0..m.rows() * m.cols() {
            let p = m.pos_of(i);
            assert_eq!(Sensor::Bits4.perceive(&m, p), m.perceive(p));
        }
    }

    #[test]
    fn ring8_by_hand() {
        let m = room();
        // (1,1): up wall, down free, left wall, right free -> 1010; diagonals: up_left wall,
        // up_right wall, down_left wall, down_right (2,2) obstacle -> 1111.
        let x = Sensor::Ring8.perceive(&m, Pos::new(1, 1));
        assert_eq!(x.code(), 0b1010_1111);
        let s = Sensor::Ring8.schema();
        assert_eq!(s.perception_count(), 256);
        assert_eq!(s.decode(x).unwrap(), vec![1, 0, 1, 0, 1, 1, 1, 1]);
        // (1,3): up wall, down free, left free, right free -> 1000; up_left, up_right walls,
        // down_left (2,2) obstacle, down_right (2,4) free -> 1110.
        assert_eq!(
            Sensor::Ring8.perceive(&m, Pos::new(1, 3)).code(),
            0b1000_1110
        );
    }

    #[test]
    fn range3_by_hand() {
        let m = room();
        // (1,1): up 1 (wall), down: (2,1),(3,1) free, (4,1) wall -> 3 -> "2-3"; left 1;
        // right: (1,2),(1,3),(1,4) free, (1,5) wall -> 4 -> "4+".
        let x = Sensor::Range3.perceive(&m, Pos::new(1, 1));
        // Digits (up, down, left, right) = (0, 1, 0, 2) in base 3: 0*27 + 1*9 + 0*3 + 2.
        assert_eq!(x.code(), 9 + 2);
        let s = Sensor::Range3.schema();
        assert_eq!(s.perception_count(), 81);
        assert_eq!(s.perception_text(x), "up=1,down=2-3,left=1,right=4+");
        assert_eq!(Sensor::of_schema(&s), Some(Sensor::Range3));
        assert_eq!(Sensor::of_schema(&Schema::bits4()), Some(Sensor::Bits4));
        assert_eq!("ring8".parse::<Sensor>().unwrap(), Sensor::Ring8);
        assert!("sonar".parse::<Sensor>().is_err());
    }

    /// Every sensor's perception of a cell contains the bumper's: `bits4_of` recovers it.
    #[test]
    fn bits4_of_recovers_the_bumper_everywhere() {
        let m = room();
        for s in Sensor::ALL {
            for i in 0..m.rows() * m.cols() {
                let p = m.pos_of(i);
                assert_eq!(s.bits4_of(s.perceive(&m, p)), m.perceive(p), "{s} at {p}");
            }
        }
        // range3 up=1, down=2-3, left=1, right=4+ (code 11): up and left blocked -> 1010.
        assert_eq!(Sensor::Range3.bits4_of(Perception::new(11)).code(), 0b1010);
        assert_eq!(
            Sensor::Ring8.bits4_of(Perception::new(0b0110_1001)).code(),
            0b0110
        );
    }

    #[test]
    fn range3_blocked_exactly_when_bits4_says_so() {
        let m = room();
        let s = Sensor::Range3.schema();
        for i in 0..m.rows() * m.cols() {
            let p = m.pos_of(i);
            if m.is_obstacle(p) {
                continue;
            }
            let codes = s.decode(Sensor::Range3.perceive(&m, p)).unwrap();
            let bits = m.perceive(p).bits();
            for d in 0..4 {
                assert_eq!(codes[d] == 0, bits[d], "cell {p}, direction {d}");
            }
        }
    }
}
