//! Random test maps (thesis Section 5.1, Step Two): border walls, scattered single-cell obstacles,
//! optionally rectangles, the start kept free. Same parameters and seed, same map.

use super::{Map, Pos};
use crate::error::{Error, Result};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// How to draw a random map.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomMapParams {
    pub rows: usize,
    pub cols: usize,
    /// Single obstacle cells scattered over the interior (distinct cells).
    pub obstacles: usize,
    /// Rectangular obstacles, placed before the single cells.
    pub rects: usize,
    /// Smallest and largest side of a rectangle, in cells.
    pub rect_side: (usize, usize),
    /// Turn free cells that cannot be reached from the start into obstacles, so that every free
    /// cell is reachable.
    pub connected: bool,
}

impl Default for RandomMapParams {
    /// The thesis's 40 x 60 room; 300 single obstacles, no rectangles.
    fn default() -> Self {
        RandomMapParams {
            rows: 40,
            cols: 60,
            obstacles: 300,
            rects: 0,
            rect_side: (2, 6),
            connected: false,
        }
    }
}

impl RandomMapParams {
    /// Draws the map for `seed`; it starts at `(1, 1)`.
    ///
    /// With `connected`, a draw whose start is walled into a pocket holding less than half of the
    /// free cells is thrown away and drawn again from a seed derived from `seed` and the attempt
    /// number: filling a pocket that held the start would leave a room of a few cells. Still one
    /// seed, one map.
    pub fn generate(&self, seed: u64) -> Result<Map> {
        if !self.connected {
            return self.draw(seed);
        }
        const ATTEMPTS: u64 = 64;
        for attempt in 0..ATTEMPTS {
            let s = if attempt == 0 {
                seed
            } else {
                crate::seed::derive(seed, &["redraw", &attempt.to_string()])
            };
            let open = self.draw(s)?;
            let reach = open.reachable_from(Pos::new(1, 1));
            let filled: Vec<bool> = open
                .obstacles()
                .iter()
                .zip(&reach)
                .map(|(&o, &r)| o || !r)
                .collect();
            let map = Map::new(format!("random-{seed}"), self.rows, self.cols, filled, None)?;
            if map.free_cells() * 2 >= open.free_cells() {
                return Ok(map);
            }
        }
        Err(Error::Invalid(format!(
            "{} obstacles and {} rectangles wall the start in on every draw ({ATTEMPTS} tries): \
             ask for fewer obstacles",
            self.obstacles, self.rects
        )))
    }

    fn draw(&self, seed: u64) -> Result<Map> {
        let (rows, cols) = (self.rows, self.cols);
        if rows < 3 || cols < 3 {
            return Err(Error::Invalid(format!(
                "a random map needs at least 3 x 3 cells (walls and one free cell), got {rows} x {cols}"
            )));
        }
        let (lo, hi) = self.rect_side;
        if self.rects > 0 && (lo == 0 || lo > hi) {
            return Err(Error::Invalid(format!(
                "rectangle sides {lo}..{hi}: expected 1 <= smallest <= largest"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let map = Map::walled(format!("random-{seed}"), rows, cols)?;
        let mut obstacle = map.obstacles().to_vec();
        let start = Pos::new(1, 1);
        let start_i = map.index(start);
        let (inner_rows, inner_cols) = (rows - 2, cols - 2);
        for _ in 0..self.rects {
            let h = rng.random_range(lo..=hi).min(inner_rows);
            let w = rng.random_range(lo..=hi).min(inner_cols);
            let r0 = 1 + rng.random_range(0..=inner_rows - h);
            let c0 = 1 + rng.random_range(0..=inner_cols - w);
            for r in r0..r0 + h {
                for c in c0..c0 + w {
                    obstacle[r * cols + c] = true;
                }
            }
        }
        obstacle[start_i] = false;
        // The free interior cells other than the start, then a partial Fisher-Yates shuffle: exactly
        // `obstacles` distinct cells, uniformly chosen.
        let mut free: Vec<usize> = (0..rows * cols)
            .filter(|&i| !obstacle[i] && i != start_i)
            .collect();
        if self.obstacles > free.len() {
            return Err(Error::Invalid(format!(
                "{} obstacles asked for, but only {} free cells are left besides the start",
                self.obstacles,
                free.len()
            )));
        }
        for k in 0..self.obstacles {
            let j = rng.random_range(k..free.len());
            free.swap(k, j);
            obstacle[free[k]] = true;
        }
        Map::new(map.name().to_owned(), rows, cols, obstacle, None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_map_and_counts_hold() {
        let p = RandomMapParams::default();
        let a = p.generate(7).unwrap();
        assert_eq!(a, p.generate(7).unwrap());
        assert_ne!(a.obstacles(), p.generate(8).unwrap().obstacles());
        let walls = 2 * 60 + 2 * 38;
        assert_eq!(a.obstacles().iter().filter(|&&o| o).count(), walls + 300);
        assert!(!a.is_obstacle(Pos::new(1, 1)));
        assert_eq!(a.start().unwrap(), Pos::new(1, 1));
    }

    #[test]
    fn connected_maps_reach_every_free_cell() {
        let p = RandomMapParams {
            obstacles: 600,
            rects: 6,
            connected: true,
            ..RandomMapParams::default()
        };
        for seed in 0..20 {
            let m = p.generate(seed).unwrap();
            assert!(m.is_connected(), "seed {seed}");
            assert!(!m.is_obstacle(Pos::new(1, 1)));
        }
    }

    #[test]
    fn connected_maps_never_wall_the_start_into_a_pocket() {
        let p = RandomMapParams {
            rects: 4,
            connected: true,
            ..RandomMapParams::default()
        };
        let open = RandomMapParams {
            connected: false,
            ..p.clone()
        };
        for seed in 0..300 {
            let m = p.generate(seed).unwrap();
            assert!(m.is_connected());
            // at least half of the interior stays free (300 + 4 rectangles take far less)
            assert!(
                m.free_cells() * 2 >= 38 * 58,
                "seed {seed}: {} free",
                m.free_cells()
            );
            assert_eq!(m, p.generate(seed).unwrap());
        }
        // Without `connected` nothing is redrawn: the map is the plain draw.
        assert_eq!(
            open.generate(3).unwrap().free_cells(),
            open.draw(3).unwrap().free_cells()
        );
    }

    #[test]
    fn too_many_obstacles_is_an_error() {
        let p = RandomMapParams {
            rows: 4,
            cols: 4,
            obstacles: 4,
            ..RandomMapParams::default()
        };
        assert!(p.generate(0).is_err());
        let p = RandomMapParams {
            rows: 4,
            cols: 4,
            obstacles: 3,
            ..RandomMapParams::default()
        };
        assert!(p.generate(0).is_ok());
    }
}
