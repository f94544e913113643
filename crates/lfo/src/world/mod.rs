//! The Roomba grid world of the spec (`docs/formats.md`): maps, perception, actions and the move rule.
//!
//! A map is data. The agent sees only its [`Perception`] (which of its four neighbours are obstacles)
//! and chooses an [`Action`]; the map alone decides where that action takes it.

mod builtin;
mod map_io;
pub mod plane;
mod random;
mod schema;
mod sensor;

pub use builtin::{TRAINING_MAPS, training_map, training_maps};
pub use map_io::{MapFormat, read_map, read_map_str, write_map, write_map_string};
pub use random::RandomMapParams;
pub use schema::{Feature, MAX_ACTIONS, MAX_PERCEPTIONS, RESERVED_COLUMNS, Schema};
pub use sensor::Sensor;

/// A map by built-in name (`maze`) or by file path.
pub fn load_map(name_or_path: &str) -> Result<Map> {
    if TRAINING_MAPS.iter().any(|(n, _)| *n == name_or_path) {
        return training_map(name_or_path);
    }
    let path = std::path::Path::new(name_or_path);
    if !path.exists() {
        let names: Vec<_> = TRAINING_MAPS.iter().map(|(n, _)| *n).collect();
        return Err(Error::Invalid(format!(
            "no map '{name_or_path}': expected a built-in map ({}) or a map file",
            names.join(", ")
        )));
    }
    read_map(path)
}

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::fmt;

/// The most cells a map may have: 2^24 (4096 x 4096, 32 MB for a map and its perceptions). It keeps
/// a corrupted map file or a mistyped `--rows` from asking for gigabytes; the thesis's maps have
/// 2400 cells.
pub const MAX_CELLS: usize = 1 << 24;

/// Checks a grid's size before anything is allocated for it.
fn check_size(name: &str, rows: usize, cols: usize) -> Result<()> {
    if rows == 0 || cols == 0 {
        return Err(Error::Invalid(format!("map '{name}': the grid is empty")));
    }
    if rows.saturating_mul(cols) > MAX_CELLS {
        return Err(Error::Invalid(format!(
            "map '{name}': a grid of {rows} x {cols} cells is too large: at most {MAX_CELLS} cells"
        )));
    }
    Ok(())
}

/// An action: its code is its index in the schema's action list ([`Schema::action_names`]).
///
/// The grid world's five actions are the codes 0..4 in the spec's order, named by the constants
/// [`Action::UP`] .. [`Action::STAND`]; the move rule ([`Action::delta`], [`Perception::blocks`])
/// knows only those. Another schema's actions are codes `0..|Y|` with their own names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Action(u8);

impl Action {
    pub const UP: Action = Action(0);
    pub const DOWN: Action = Action(1);
    pub const LEFT: Action = Action(2);
    pub const RIGHT: Action = Action(3);
    pub const STAND: Action = Action(4);
    /// The grid world's five actions, in code order.
    pub const GRID: [Action; 5] = [
        Action::UP,
        Action::DOWN,
        Action::LEFT,
        Action::RIGHT,
        Action::STAND,
    ];
    /// The four moves, in the order of the perception bits.
    pub const MOVES: [Action; 4] = [Action::UP, Action::DOWN, Action::LEFT, Action::RIGHT];
    /// Number of grid actions, `|Y|` of the thesis.
    pub const GRID_COUNT: usize = 5;

    /// The action of code `code` (below [`MAX_ACTIONS`]).
    #[inline]
    pub const fn new(code: u8) -> Action {
        assert!((code as usize) < MAX_ACTIONS, "an action code is below 16");
        Action(code)
    }

    #[inline]
    pub fn code(self) -> u8 {
        self.0
    }

    /// The code as an index into an [`crate::agents::ActionDist`].
    #[inline]
    pub const fn index(self) -> usize {
        // Every code is below `MAX_ACTIONS` (`new` asserts it): the mask changes no value, and
        // lets the compiler drop the bounds check of every table of `MAX_ACTIONS` entries.
        self.0 as usize & (MAX_ACTIONS - 1)
    }

    /// The grid action with this code, if it is one of 0..4.
    pub fn from_code(code: u8) -> Option<Action> {
        Action::GRID.get(usize::from(code)).copied()
    }

    /// The lower-case name a grid action has in trace files; `a<code>` past the grid's five.
    pub fn name(self) -> &'static str {
        const NAMES: [&str; MAX_ACTIONS] = [
            "up", "down", "left", "right", "stand", "a5", "a6", "a7", "a8", "a9", "a10", "a11",
            "a12", "a13", "a14", "a15",
        ];
        NAMES[self.index()]
    }

    /// The grid action of a name.
    pub fn from_name(name: &str) -> Option<Action> {
        Action::GRID.into_iter().find(|a| a.name() == name)
    }

    /// The opposite move (`stand` is its own opposite; so is any action outside the grid's).
    #[inline]
    pub fn opposite(self) -> Action {
        // A table rather than a match: ZigZag asks this twice a step.
        const OPPOSITE: [u8; MAX_ACTIONS] = {
            let mut t = [0u8; MAX_ACTIONS];
            let mut a = 0;
            while a < MAX_ACTIONS {
                t[a] = a as u8;
                a += 1;
            }
            t[0] = 1;
            t[1] = 0;
            t[2] = 3;
            t[3] = 2;
            t
        };
        Action(OPPOSITE[self.index()])
    }

    pub fn is_vertical(self) -> bool {
        matches!(self, Action::UP | Action::DOWN)
    }

    /// Row and column offsets of the move (a table, for the same reason as [`Perception::blocks`]);
    /// no move for an action outside the grid's five.
    #[inline]
    pub fn delta(self) -> (isize, isize) {
        const DELTA: [(isize, isize); MAX_ACTIONS] = {
            let mut d = [(0, 0); MAX_ACTIONS];
            d[0] = (-1, 0);
            d[1] = (1, 0);
            d[2] = (0, -1);
            d[3] = (0, 1);
            d
        };
        DELTA[self.index()]
    }
}

impl fmt::Display for Action {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Grid actions serialise by name (`up`), as the spec's files write them; others by code.
impl Serialize for Action {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        if self.index() < Action::GRID_COUNT {
            s.serialize_str(self.name())
        } else {
            s.serialize_u8(self.0)
        }
    }
}

impl<'de> Deserialize<'de> for Action {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Action, D::Error> {
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Form {
            Code(u8),
            Name(String),
        }
        match Form::deserialize(d)? {
            Form::Code(c) if usize::from(c) < MAX_ACTIONS => Ok(Action(c)),
            Form::Code(c) => Err(serde::de::Error::custom(format!(
                "action code {c}: expected 0..{}",
                MAX_ACTIONS - 1
            ))),
            Form::Name(n) => Action::from_name(&n).ok_or_else(|| {
                serde::de::Error::custom(format!(
                    "unknown action '{n}': expected up, down, left, right or stand"
                ))
            }),
        }
    }
}

/// What the agent perceives, as a code of its schema (see [`Schema::encode`]).
///
/// For the thesis's sensor the code is `8*up + 4*down + 2*left + right`, 0..15, a bit set when that
/// neighbour is an obstacle; the bit accessors and [`Perception::blocks`] read that sensor's codes.
///
/// The code is held as four little-endian bytes, not a `u32`, so that the type is byte-aligned:
/// an [`Observation`](crate::trace::Observation) (a perception and an action) is then five bytes
/// rather than eight, and a trace is mostly observations. Reading it is one unaligned load.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Perception([u8; 4]);

// Ordered and serialised as its code, not as its bytes.
impl Ord for Perception {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.code().cmp(&other.code())
    }
}

impl PartialOrd for Perception {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Serialize for Perception {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        self.code().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Perception {
    fn deserialize<D: serde::Deserializer<'de>>(
        deserializer: D,
    ) -> std::result::Result<Self, D::Error> {
        u32::deserialize(deserializer).map(Perception::new)
    }
}

impl Perception {
    /// Number of distinct perceptions of the thesis's sensor, `|X|`.
    pub const COUNT: usize = 16;

    /// The perception of any schema's code.
    #[inline]
    pub const fn new(code: u32) -> Perception {
        Perception(code.to_le_bytes())
    }

    /// The thesis sensor's perception with this code, if it is one of 0..15.
    pub fn from_code(code: u8) -> Option<Perception> {
        (code < 16).then_some(Perception::new(u32::from(code)))
    }

    pub fn from_bits(up: bool, down: bool, left: bool, right: bool) -> Perception {
        Perception::new(
            u32::from(up) << 3 | u32::from(down) << 2 | u32::from(left) << 1 | u32::from(right),
        )
    }

    #[inline]
    pub const fn code(self) -> u32 {
        u32::from_le_bytes(self.0)
    }

    /// The code as an index into a table.
    #[inline]
    pub fn index(self) -> usize {
        self.code() as usize
    }

    /// The four bits in spec order `up, down, left, right`.
    pub fn bits(self) -> [bool; 4] {
        [self.up(), self.down(), self.left(), self.right()]
    }

    pub fn up(self) -> bool {
        self.code() & 8 != 0
    }
    pub fn down(self) -> bool {
        self.code() & 4 != 0
    }
    pub fn left(self) -> bool {
        self.code() & 2 != 0
    }
    pub fn right(self) -> bool {
        self.code() & 1 != 0
    }

    /// Whether a move in direction `a` is blocked. `stand` is never blocked.
    #[inline]
    pub fn blocks(self, a: Action) -> bool {
        // A mask per action instead of a match: random strategies pick `a` at random, and a
        // branch on it would mispredict in the simulator's inner loop.
        const BIT: [u32; MAX_ACTIONS] = [8, 4, 2, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        self.code() & BIT[a.index()] != 0
    }

    /// The moves that are not blocked, in code order.
    pub fn free_moves(self) -> impl Iterator<Item = Action> {
        Action::MOVES.into_iter().filter(move |&a| !self.blocks(a))
    }
}

impl fmt::Display for Perception {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.code() < 16 {
            let [u, d, l, r] = self.bits().map(u8::from);
            write!(f, "{u}{d}{l}{r}")
        } else {
            write!(f, "#{}", self.code())
        }
    }
}

/// A cell, `(row, col)`, zero-based from the top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Pos {
    pub row: u32,
    pub col: u32,
}

impl Pos {
    pub fn new(row: u32, col: u32) -> Pos {
        Pos { row, col }
    }
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.row, self.col)
    }
}

/// A rectangular grid of free and obstacle cells, with an optional explicit start.
///
/// The perception of every cell is computed once, when the map is built: the simulator and the
/// trace validator then read it from a table instead of looking at four neighbours each step.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Map {
    name: String,
    rows: usize,
    cols: usize,
    obstacle: Vec<bool>,
    start: Option<Pos>,
    perception: Vec<Perception>,
}

impl Map {
    /// A map from its cells in row-major order (`true` = obstacle). Fails when the grid is empty,
    /// the cell count does not match, or the start is outside the grid or on an obstacle.
    pub fn new(
        name: impl Into<String>,
        rows: usize,
        cols: usize,
        obstacle: Vec<bool>,
        start: Option<Pos>,
    ) -> Result<Map> {
        let name = name.into();
        check_size(&name, rows, cols)?;
        if obstacle.len() != rows * cols {
            return Err(Error::Invalid(format!(
                "map '{name}': {} cells given for a {rows} x {cols} grid",
                obstacle.len()
            )));
        }
        let mut map = Map {
            name,
            rows,
            cols,
            obstacle,
            start: None,
            perception: Vec::new(),
        };
        if let Some(s) = start {
            if !map.contains(s) {
                return Err(Error::Invalid(format!(
                    "map '{}': start {s} is outside the {rows} x {cols} grid",
                    map.name
                )));
            }
            if map.is_obstacle(s) {
                return Err(Error::Invalid(format!(
                    "map '{}': start {s} is on an obstacle",
                    map.name
                )));
            }
            map.start = Some(s);
        }
        map.perception = (0..rows * cols)
            .map(|i| map.compute_perception(map.pos_of(i)))
            .collect();
        Ok(map)
    }

    /// An empty room of `rows x cols` cells with border walls.
    pub fn walled(name: impl Into<String>, rows: usize, cols: usize) -> Result<Map> {
        let name = name.into();
        check_size(&name, rows, cols)?;
        let obstacle = (0..rows * cols)
            .map(|i| {
                let (r, c) = (i / cols.max(1), i % cols.max(1));
                r == 0 || c == 0 || r + 1 == rows || c + 1 == cols
            })
            .collect();
        Map::new(name, rows, cols, obstacle, None)
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same map under another name.
    pub fn with_name(mut self, name: impl Into<String>) -> Map {
        self.name = name.into();
        self
    }

    pub fn rows(&self) -> usize {
        self.rows
    }

    pub fn cols(&self) -> usize {
        self.cols
    }

    pub fn contains(&self, p: Pos) -> bool {
        (p.row as usize) < self.rows && (p.col as usize) < self.cols
    }

    /// Row-major index of a cell inside the grid.
    pub fn index(&self, p: Pos) -> usize {
        p.row as usize * self.cols + p.col as usize
    }

    pub fn pos_of(&self, index: usize) -> Pos {
        Pos::new((index / self.cols) as u32, (index % self.cols) as u32)
    }

    /// Whether the cell is an obstacle; cells outside the grid are.
    pub fn is_obstacle(&self, p: Pos) -> bool {
        !self.contains(p) || self.obstacle[self.index(p)]
    }

    /// Whether the cell at `(row, col)` is an obstacle, for signed coordinates off the grid too.
    pub fn is_obstacle_at(&self, row: isize, col: isize) -> bool {
        if row < 0 || col < 0 {
            return true;
        }
        self.is_obstacle(Pos::new(row as u32, col as u32))
    }

    /// The explicit start, if the map file gave one.
    pub fn explicit_start(&self) -> Option<Pos> {
        self.start
    }

    /// The same map with another explicit start (checked like [`Map::new`]).
    pub fn with_start(self, start: Option<Pos>) -> Result<Map> {
        Map::new(self.name, self.rows, self.cols, self.obstacle, start)
    }

    /// Where the agent starts: the explicit start, else the first free cell of the interior in
    /// row-major order (`(1, 1)` on a walled map), else the first free cell of the grid.
    pub fn start(&self) -> Result<Pos> {
        if let Some(s) = self.start {
            return Ok(s);
        }
        let interior = (1..self.rows.saturating_sub(1)).flat_map(|r| {
            (1..self.cols.saturating_sub(1)).map(move |c| Pos::new(r as u32, c as u32))
        });
        interior
            .chain((0..self.rows * self.cols).map(|i| self.pos_of(i)))
            .find(|&p| !self.is_obstacle(p))
            .ok_or_else(|| Error::Invalid(format!("map '{}' has no free cell", self.name)))
    }

    fn compute_perception(&self, p: Pos) -> Perception {
        let (r, c) = (p.row as isize, p.col as isize);
        Perception::from_bits(
            self.is_obstacle_at(r - 1, c),
            self.is_obstacle_at(r + 1, c),
            self.is_obstacle_at(r, c - 1),
            self.is_obstacle_at(r, c + 1),
        )
    }

    /// What an agent at `p` perceives.
    pub fn perceive(&self, p: Pos) -> Perception {
        self.perception[self.index(p)]
    }

    /// The perception at a cell index (see [`Map::index`]); the simulator's fast path.
    pub fn perceive_index(&self, index: usize) -> Perception {
        self.perception[index]
    }

    /// The move rule: where action `a` takes an agent at `p`. A blocked move leaves it in place.
    pub fn step(&self, p: Pos, a: Action) -> Pos {
        self.pos_of(self.step_index(self.index(p), a))
    }

    /// [`Map::step`] on cell indices.
    #[inline]
    pub fn step_index(&self, index: usize, a: Action) -> usize {
        if self.perception[index].blocks(a) {
            return index;
        }
        // A free move stays inside the grid (outside counts as obstacle), so this cannot wrap.
        let (dr, dc) = a.delta();
        index.wrapping_add_signed(dr * self.cols as isize + dc)
    }

    /// Number of free cells.
    pub fn free_cells(&self) -> usize {
        self.obstacle.iter().filter(|&&o| !o).count()
    }

    /// The free cells reachable from `from` by moves (breadth-first), as a mask over cell indices.
    pub fn reachable_from(&self, from: Pos) -> Vec<bool> {
        let mut seen = vec![false; self.rows * self.cols];
        if self.is_obstacle(from) {
            return seen;
        }
        let mut queue = std::collections::VecDeque::from([self.index(from)]);
        seen[self.index(from)] = true;
        while let Some(i) = queue.pop_front() {
            for a in Action::MOVES {
                let j = self.step_index(i, a);
                if !seen[j] {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
        seen
    }

    /// Whether every free cell can be reached from the start.
    pub fn is_connected(&self) -> bool {
        match self.start() {
            Ok(s) => self.reachable_from(s).iter().filter(|&&r| r).count() == self.free_cells(),
            Err(_) => false,
        }
    }

    /// The obstacle flags in row-major order.
    pub fn obstacles(&self) -> &[bool] {
        &self.obstacle
    }

    /// The map as text, one line per row (`#` obstacle, `.` free, `S` explicit start), without comments.
    pub fn to_ascii(&self) -> String {
        let mut s = String::with_capacity(self.rows * (self.cols + 1));
        for r in 0..self.rows {
            for c in 0..self.cols {
                let p = Pos::new(r as u32, c as u32);
                s.push(if Some(p) == self.start {
                    'S'
                } else if self.is_obstacle(p) {
                    '#'
                } else {
                    '.'
                });
            }
            s.push('\n');
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perceptions_order_and_serialise_as_their_codes() {
        // Stored as little-endian bytes: a byte-wise order would put 256 before 1.
        let (one, big) = (Perception::new(1), Perception::new(256));
        assert!(one < big);
        assert_eq!(big.code(), 256);
        assert_eq!(serde_json::to_string(&big).unwrap(), "256");
        assert_eq!(serde_json::from_str::<Perception>("256").unwrap(), big);
        let mut v = vec![Perception::new(70_000), big, one];
        v.sort();
        assert_eq!(v, [one, big, Perception::new(70_000)]);
    }

    fn tiny() -> Map {
        // #####
        // #..##
        // #...#
        // #####
        let text = "#####\n#..##\n#...#\n#####\n";
        read_map_str(text, "<tiny>").unwrap()
    }

    #[test]
    fn perception_codes_follow_the_spec() {
        assert_eq!(Perception::from_bits(true, false, false, false).code(), 8);
        assert_eq!(Perception::from_bits(false, true, false, false).code(), 4);
        assert_eq!(Perception::from_bits(false, false, true, false).code(), 2);
        assert_eq!(Perception::from_bits(false, false, false, true).code(), 1);
        for code in 0..16 {
            let p = Perception::from_code(code).unwrap();
            let [u, d, l, r] = p.bits();
            assert_eq!(Perception::from_bits(u, d, l, r), p);
        }
        assert!(Perception::from_code(16).is_none());
    }

    #[test]
    fn perception_on_a_tiny_map() {
        let m = tiny();
        // (1,1): up wall, down free, left wall, right free -> 1010 = 10
        assert_eq!(m.perceive(Pos::new(1, 1)).code(), 8 + 2);
        // (1,2): up, right blocked; down (2,2) free; left free -> 1001 = 9
        assert_eq!(m.perceive(Pos::new(1, 2)).code(), 8 + 1);
        // (2,3): up (1,3) obstacle, down wall, left free, right wall -> 1101 = 13
        assert_eq!(m.perceive(Pos::new(2, 3)).code(), 8 + 4 + 1);
        assert_eq!(m.start().unwrap(), Pos::new(1, 1));
    }

    #[test]
    fn blocked_moves_stand_and_free_moves_move() {
        let m = tiny();
        let p = Pos::new(1, 1);
        assert_eq!(m.step(p, Action::UP), p);
        assert_eq!(m.step(p, Action::LEFT), p);
        assert_eq!(m.step(p, Action::STAND), p);
        assert_eq!(m.step(p, Action::RIGHT), Pos::new(1, 2));
        assert_eq!(m.step(p, Action::DOWN), Pos::new(2, 1));
        assert_eq!(m.step(Pos::new(1, 2), Action::RIGHT), Pos::new(1, 2));
    }

    #[test]
    fn outside_counts_as_obstacle() {
        // A map with no border walls: the edge of the grid still blocks.
        let m = Map::new("open", 1, 2, vec![false, false], None).unwrap();
        assert_eq!(m.perceive(Pos::new(0, 0)).code(), 8 + 4 + 2);
        assert_eq!(m.step(Pos::new(0, 0), Action::LEFT), Pos::new(0, 0));
        assert_eq!(m.start().unwrap(), Pos::new(0, 0));
    }

    #[test]
    fn start_rules() {
        let err = Map::new("x", 1, 2, vec![true, false], Some(Pos::new(0, 0))).unwrap_err();
        assert!(err.to_string().contains("on an obstacle"), "{err}");
        assert!(
            Map::new("x", 1, 1, vec![true], None)
                .unwrap()
                .start()
                .is_err()
        );
        assert!(Map::new("x", 0, 3, vec![], None).is_err());
        let walled = Map::walled("w", 40, 60).unwrap();
        assert_eq!(walled.start().unwrap(), Pos::new(1, 1));
        assert_eq!(walled.free_cells(), 38 * 58);
        assert!(walled.is_connected());
    }

    #[test]
    fn action_names_and_codes_round_trip() {
        for a in Action::GRID {
            assert_eq!(Action::from_name(a.name()), Some(a));
            assert_eq!(Action::from_code(a.code()), Some(a));
            assert_eq!(a.opposite().opposite(), a);
        }
        assert_eq!(Action::from_name("jump"), None);
        assert_eq!(Action::from_code(5), None);
    }
}
