//! The motion rule of the continuous world: a disc that moves forward until it touches an obstacle,
//! and range rays. Both are exact: the forward move is a swept circle against every obstacle square
//! it could reach (no tunnelling through a thin wall at any step size), and a ray walks the grid cell
//! by cell (Amanatides and Woo's traversal), so neither depends on a sampling step.

use super::{Heading, Pose};
use crate::error::{Error, Result};
use crate::world::{Action, MAX_ACTIONS, Map};
use serde::{Deserialize, Serialize};

/// How far the robot keeps from an obstacle after a move that touched it, in cells. Contact is
/// computed for a disc this much larger than the robot, so rounding in the next position can never
/// put the robot's own disc into a wall; 1e-9 cells is far below anything a sensor bins.
pub const CONTACT_SKIN: f64 = 1e-9;

/// The continuous world's settings: the robot's size, its step, and the angles it can turn by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlaneSettings {
    /// The robot's radius in cells, in `(0, 0.5)`: it fits in a free cell.
    pub radius: f64,
    /// The length of a `forward` move in cells, in `(0, 10]`.
    pub step: f64,
    /// The rotation angles in whole degrees, each in `1..=180`, distinct; one `rotate_left` and one
    /// `rotate_right` action per angle (180 rotates the same way either side, but stays two actions
    /// so that every angle has its pair).
    pub angles: Vec<u16>,
}

impl Default for PlaneSettings {
    fn default() -> PlaneSettings {
        PlaneSettings {
            radius: 0.35,
            step: 0.25,
            angles: vec![15, 45, 90, 180],
        }
    }
}

impl PlaneSettings {
    /// The most rotation angles: two actions each, plus `forward` and `stand`, within
    /// [`MAX_ACTIONS`].
    pub const MAX_ANGLES: usize = (MAX_ACTIONS - 2) / 2;

    /// The settings, checked: each bound as documented on the fields.
    pub fn check(&self) -> Result<()> {
        let bad = |what: String| Err(Error::Invalid(format!("continuous world: {what}")));
        if !(self.radius > 0.0 && self.radius < 0.5) {
            return bad(format!(
                "radius {}: expected a number in (0, 0.5) cells",
                self.radius
            ));
        }
        if !(self.step > 0.0 && self.step <= 10.0) {
            return bad(format!(
                "step {}: expected a number in (0, 10] cells",
                self.step
            ));
        }
        if self.angles.is_empty() || self.angles.len() > Self::MAX_ANGLES {
            return bad(format!(
                "{} rotation angles: expected 1 to {}",
                self.angles.len(),
                Self::MAX_ANGLES
            ));
        }
        for (i, &a) in self.angles.iter().enumerate() {
            if !(1..=180).contains(&a) || self.angles[..i].contains(&a) {
                return bad(format!(
                    "rotation angle {a}: expected distinct whole degrees in 1..=180"
                ));
            }
        }
        Ok(())
    }

    /// The action set of these settings (see [`PlaneActions`]).
    pub fn actions(&self) -> PlaneActions {
        PlaneActions {
            angles: self.angles.clone(),
        }
    }
}

/// What an action does in the continuous world.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    Forward,
    /// A rotation by whole degrees; positive is counter-clockwise (`rotate_left`).
    Rotate(i32),
    Stand,
}

/// The continuous world's actions, as codes: `forward` is 0, then `rotate_left_A` for each angle
/// `A` in the settings' order, then `rotate_right_A` likewise, then `stand`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlaneActions {
    angles: Vec<u16>,
}

impl PlaneActions {
    pub const FORWARD: Action = Action::new(0);

    pub fn count(&self) -> usize {
        2 * self.angles.len() + 2
    }

    /// The rotation angles, in code order.
    pub fn angles(&self) -> &[u16] {
        &self.angles
    }

    pub fn stand(&self) -> Action {
        Action::new((2 * self.angles.len() + 1) as u8)
    }

    /// The rotation by `degrees` to the left (counter-clockwise), if the settings have the angle.
    pub fn left(&self, degrees: u16) -> Option<Action> {
        self.angle_index(degrees).map(|i| Action::new(1 + i as u8))
    }

    /// The rotation by `degrees` to the right (clockwise), if the settings have the angle.
    pub fn right(&self, degrees: u16) -> Option<Action> {
        self.angle_index(degrees)
            .map(|i| Action::new((1 + self.angles.len() + i) as u8))
    }

    fn angle_index(&self, degrees: u16) -> Option<usize> {
        self.angles.iter().position(|&a| a == degrees)
    }

    /// Every rotation, left ones first.
    pub fn rotations(&self) -> impl Iterator<Item = Action> + '_ {
        (1..=2 * self.angles.len()).map(|c| Action::new(c as u8))
    }

    /// The rotations to the left (`left`) or to the right.
    pub fn rotations_to(&self, left: bool) -> impl Iterator<Item = Action> + '_ {
        let first = if left { 1 } else { 1 + self.angles.len() };
        (first..first + self.angles.len()).map(|c| Action::new(c as u8))
    }

    /// The action set whose [`PlaneActions::names`] are `names` (a trace's schema), if they are one.
    pub fn from_names(names: &[String]) -> Result<PlaneActions> {
        let bad = || {
            Error::Invalid(format!(
                "actions {}: expected the continuous world's (forward, rotate_left_A for each \
                 angle A, rotate_right_A for each, stand)",
                names.join(", ")
            ))
        };
        let k = names
            .len()
            .checked_sub(2)
            .filter(|k| k % 2 == 0)
            .ok_or_else(bad)?
            / 2;
        let angles = names[1..=k]
            .iter()
            .map(|n| n.strip_prefix("rotate_left_").and_then(|a| a.parse().ok()))
            .collect::<Option<Vec<u16>>>()
            .ok_or_else(bad)?;
        let actions = PlaneActions { angles };
        if actions.names() != names {
            return Err(bad());
        }
        PlaneSettings {
            angles: actions.angles.clone(),
            ..PlaneSettings::default()
        }
        .check()?;
        Ok(actions)
    }

    /// What action `a` does; `stand` for a code past the set.
    #[inline]
    pub fn motion(&self, a: Action) -> Motion {
        let (c, k) = (a.index(), self.angles.len());
        match c {
            0 => Motion::Forward,
            c if c <= k => Motion::Rotate(i32::from(self.angles[c - 1])),
            c if c <= 2 * k => Motion::Rotate(-i32::from(self.angles[c - 1 - k])),
            _ => Motion::Stand,
        }
    }

    /// The action names in code order: `forward`, `rotate_left_15`, ..., `rotate_right_15`, ...,
    /// `stand`.
    pub fn names(&self) -> Vec<String> {
        let mut names = vec!["forward".to_owned()];
        for side in ["left", "right"] {
            names.extend(self.angles.iter().map(|a| format!("rotate_{side}_{a}")));
        }
        names.push("stand".to_owned());
        names
    }
}

/// Which bumpers a forward move fired: where the contact point lies, seen from the robot's heading.
/// `front` covers bearings within 30 degrees of straight ahead, `left` and `right` the rest of each
/// side. A move that touches two obstacles at once can fire two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Bump {
    pub left: bool,
    pub front: bool,
    pub right: bool,
}

impl Bump {
    pub const NONE: Bump = Bump {
        left: false,
        front: false,
        right: false,
    };

    pub fn any(self) -> bool {
        self.left || self.front || self.right
    }
}

/// The result of one action: the new pose and the bumpers it fired.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Moved {
    pub pose: Pose,
    pub bump: Bump,
}

/// A map as a continuous plane, with the robot's settings.
#[derive(Debug, Clone)]
pub struct Plane<'m> {
    map: &'m Map,
    settings: PlaneSettings,
    actions: PlaneActions,
    /// The unit vector of every whole-degree heading, computed once: a step casts several rays.
    units: Vec<(f64, f64)>,
    /// The reciprocals of each unit vector's components (infinite for a zero component).
    inverses: Vec<(f64, f64)>,
    /// Per cell, the Chebyshev distance to the nearest obstacle: what the fast paths of a move
    /// and a ray look up (see [`Plane::free_around`]), and the obstacle test of a ray (an
    /// obstacle's clearance is 0).
    clear: Clearance,
}

/// Per cell, the Chebyshev distance in cells to the nearest obstacle cell (0 on an obstacle, 1
/// beside one, capped at 255), the grid padded with a ring of obstacle cells (off the grid counts
/// as obstacle): a ray that starts on the grid stops at the ring at the latest, so the cells it
/// visits are all in the table, found by one index that moves by one cell or one row per step.
#[derive(Debug, Clone)]
struct Clearance {
    /// Row-major, `(rows + 2) x width`; the first and last row and column are the ring.
    cells: Vec<u8>,
    /// The padded row length, `cols + 2`.
    width: usize,
    rows: isize,
    cols: isize,
}

impl Clearance {
    /// The index of any cell beyond the ring: past the table, and so is any index a ray's first
    /// step (a cell or a row) makes of it, so the ray stops at once, as off the grid it must
    /// (see [`Clearance::at`]).
    const OFF: usize = usize::MAX / 2;

    /// The Chebyshev distance transform of the map's obstacles: two passes of the 8-neighbour
    /// chamfer over the grid inside the ring, exact for the Chebyshev metric.
    fn new(map: &Map) -> Clearance {
        let (rows, cols) = (map.rows(), map.cols());
        let width = cols + 2;
        let mut cells = vec![0u8; (rows + 2) * width];
        for (i, &obstacle) in map.obstacles().iter().enumerate() {
            if !obstacle {
                cells[(i / cols + 1) * width + i % cols + 1] = 255;
            }
        }
        // The four neighbours a row-major pass has already seen, as index offsets back (and,
        // for the backward pass, forward).
        let seen = [width + 1, width, width - 1, 1];
        for r in 1..=rows {
            for i in r * width + 1..=r * width + cols {
                let n = seen.iter().map(|&d| cells[i - d]).min().unwrap_or(255);
                cells[i] = cells[i].min(n.saturating_add(1));
            }
        }
        for r in (1..=rows).rev() {
            for i in (r * width + 1..=r * width + cols).rev() {
                let n = seen.iter().map(|&d| cells[i + d]).min().unwrap_or(255);
                cells[i] = cells[i].min(n.saturating_add(1));
            }
        }
        Clearance {
            cells,
            width,
            rows: rows as isize,
            cols: cols as isize,
        }
    }

    /// The table index of cell `(row, col)` of the map (the ring is row and column -1 and
    /// `rows`, `cols`), [`Clearance::OFF`] beyond the ring.
    #[inline]
    fn index(&self, row: isize, col: isize) -> usize {
        if (-1..=self.rows).contains(&row) && (-1..=self.cols).contains(&col) {
            (row + 1) as usize * self.width + (col + 1) as usize
        } else {
            Self::OFF
        }
    }

    /// The clearance of the cell at table index `cell`; 0 (an obstacle) past the table.
    #[inline]
    fn at(&self, cell: usize) -> u8 {
        self.cells.get(cell).copied().unwrap_or(0)
    }
}

/// A point located on the grid once, for the several rays cast from it at a step: its cell, and
/// how far around it is free.
#[derive(Debug, Clone, Copy)]
pub(super) struct Spot {
    x: f64,
    y: f64,
    row: isize,
    col: isize,
    /// The cell's index in the clearance table.
    cell: usize,
    /// [`Plane::free_around`] the point.
    free: f64,
}

impl<'m> Plane<'m> {
    pub fn new(map: &'m Map, settings: PlaneSettings) -> Result<Plane<'m>> {
        settings.check()?;
        let actions = settings.actions();
        let units: Vec<(f64, f64)> = (0..360).map(|d| Heading::new(d).unit()).collect();
        let inverses = units.iter().map(|&(dx, dy)| (1.0 / dx, 1.0 / dy)).collect();
        Ok(Plane {
            map,
            settings,
            actions,
            units,
            inverses,
            clear: Clearance::new(map),
        })
    }

    pub fn map(&self) -> &'m Map {
        self.map
    }

    pub fn settings(&self) -> &PlaneSettings {
        &self.settings
    }

    pub fn actions(&self) -> &PlaneActions {
        &self.actions
    }

    /// The unit vector of a heading (from the table).
    #[inline]
    pub fn unit(&self, h: Heading) -> (f64, f64) {
        self.units[usize::from(h.degrees())]
    }

    /// Where the robot starts: the centre of the map's start cell, heading `right`.
    pub fn start(&self) -> Result<Pose> {
        Ok(Pose::at_cell(self.map.start()?, Heading::RIGHT))
    }

    /// Whether the robot's disc at `pose` is clear of every obstacle (touching is clear): what
    /// every reachable pose satisfies.
    pub fn is_clear(&self, pose: Pose) -> bool {
        self.clearance(pose) >= self.settings.radius
    }

    /// The distance from the disc's centre to the nearest obstacle square within reach of the disc
    /// (at most `radius + 1`; `f64::INFINITY` when none is that close).
    pub fn clearance(&self, pose: Pose) -> f64 {
        let reach = self.settings.radius + 1.0;
        let mut best = f64::INFINITY;
        self.for_obstacles_near(pose.x, pose.y, pose.x, pose.y, reach, |x0, y0| {
            best = best.min(distance_to_square(pose.x, pose.y, x0, y0));
        });
        best
    }

    /// Every obstacle square (by its top-left corner) meeting the box of `[xa, xb] x [ya, yb]`
    /// grown by `margin` (and a hair more), cells off the grid included (they are obstacles).
    #[inline]
    fn for_obstacles_near(
        &self,
        xa: f64,
        ya: f64,
        xb: f64,
        yb: f64,
        margin: f64,
        mut f: impl FnMut(f64, f64),
    ) {
        // A little wider than asked: a square exactly `margin` away (touching) must be in.
        let margin = margin + 1e-6;
        let c0 = floor(xa.min(xb) - margin);
        let c1 = floor(xa.max(xb) + margin);
        let r0 = floor(ya.min(yb) - margin);
        let r1 = floor(ya.max(yb) + margin);
        for r in r0..=r1 {
            for c in c0..=c1 {
                if self.map.is_obstacle_at(r, c) {
                    f(c as f64, r as f64);
                }
            }
        }
    }

    /// The outcome of action `a` at `pose`: a rotation turns in place, `forward` moves the
    /// disc along its heading until it would touch an obstacle (the bumpers then fire), `stand`
    /// does nothing.
    #[inline]
    pub fn apply(&self, pose: Pose, a: Action) -> Moved {
        match self.actions.motion(a) {
            Motion::Forward => self.forward(pose),
            Motion::Rotate(d) => Moved {
                pose: Pose {
                    heading: pose.heading.turned(d),
                    ..pose
                },
                bump: Bump::NONE,
            },
            Motion::Stand => Moved {
                pose,
                bump: Bump::NONE,
            },
        }
    }

    /// The forward move: a swept circle of radius `radius + CONTACT_SKIN` against every obstacle
    /// square the sweep's box meets; the move stops at the first contact.
    fn forward(&self, pose: Pose) -> Moved {
        let (dx, dy) = self.unit(pose.heading);
        let s = self.settings.step;
        let r = self.settings.radius + CONTACT_SKIN;
        let (bx, by) = (pose.x + dx * s, pose.y + dy * s);
        if self.free_around(pose.x, pose.y) >= s + r {
            return Moved {
                pose: Pose::new(bx, by, pose.heading),
                bump: Bump::NONE,
            };
        }
        // The squares met first within the step (a move can touch a few at once: a corner of
        // two walls, a wall of two squares; more than `MET` at one instant only at a point where
        // more squares meet than the bumpers tell apart).
        const MET: usize = 8;
        let (inv_x, inv_y) = self.inverses[usize::from(pose.heading.degrees())];
        let ray = Ray {
            x: pose.x,
            y: pose.y,
            dx,
            dy,
            inv_x,
            inv_y,
        };
        let mut first = s;
        let mut met = [(0.0, 0.0); MET];
        let mut n = 0;
        self.for_obstacles_near(pose.x, pose.y, bx, by, r, |x0, y0| {
            if let Some(t) = contact_time(&ray, x0, y0, r) {
                if t < first - 1e-12 {
                    n = 0;
                }
                if t <= first + 1e-12 {
                    if n < MET {
                        met[n] = (x0, y0);
                        n += 1;
                    }
                    first = first.min(t);
                }
            }
        });
        if n == 0 {
            return Moved {
                pose: Pose::new(bx, by, pose.heading),
                bump: Bump::NONE,
            };
        }
        let (x, y) = (pose.x + dx * first, pose.y + dy * first);
        // The bumpers: each square met, by the bearing of its nearest point.
        let mut bump = Bump::NONE;
        for &(x0, y0) in &met[..n] {
            let (qx, qy) = (x.clamp(x0, x0 + 1.0), y.clamp(y0, y0 + 1.0));
            let (ex, ey) = (qx - x, qy - y);
            // Forward is (dx, dy); the robot's left is (dy, -dx) in map coordinates.
            let ahead = ex * dx + ey * dy;
            let left = ex * dy - ey * dx;
            let bearing = left.atan2(ahead).to_degrees();
            if bearing.abs() <= 30.0 {
                bump.front = true;
            } else if bearing > 0.0 {
                bump.left = true;
            } else {
                bump.right = true;
            }
        }
        Moved {
            pose: Pose::new(x, y, pose.heading),
            bump,
        }
    }

    /// How far from `(x, y)` the nearest obstacle is at least. With clearance `c` at its cell,
    /// every cell within Chebyshev distance `c - 1` is free: the point is at least its distance to
    /// the edge of that block of cells from any obstacle.
    #[inline]
    pub fn free_around(&self, x: f64, y: f64) -> f64 {
        self.spot(x, y).free
    }

    /// The point `(x, y)` located on the grid, for several rays from it.
    #[inline]
    pub(super) fn spot(&self, x: f64, y: f64) -> Spot {
        let (row, col) = (floor(y), floor(x));
        let cell = self.clear.index(row, col);
        let clear = f64::from(self.clear.at(cell));
        let (fx, fy) = (x - col as f64, y - row as f64);
        // Off the grid (clearance 0) every term but a NaN's is negative: 0.
        let free = (fx + clear - 1.0)
            .min(clear - fx)
            .min(fy + clear - 1.0)
            .min(clear - fy)
            .max(0.0);
        Spot {
            x,
            y,
            row,
            col,
            cell,
            free,
        }
    }

    /// The distance from the disc's centre along heading `h` to the first obstacle, looking at
    /// most `max` cells (`max` when nothing is closer). Exact: the ray visits the cells it crosses
    /// in order.
    pub fn ray(&self, x: f64, y: f64, h: Heading, max: f64) -> f64 {
        self.ray_from(&self.spot(x, y), h, max)
    }

    /// [`Plane::ray`] from a located point.
    #[inline]
    pub(super) fn ray_from(&self, spot: &Spot, h: Heading, max: f64) -> f64 {
        if spot.free >= max {
            return max;
        }
        let (dx, dy) = self.unit(h);
        let (inv_x, inv_y) = self.inverses[usize::from(h.degrees())];
        // The ray parameter at the next vertical and horizontal grid line, the step between
        // lines, and the step of the table index, per axis (the reciprocals are tabled: a step
        // casts several rays).
        let axis = |p: f64, d: f64, inv: f64, cell: isize, stride: usize| -> (isize, f64, f64) {
            let stride = stride as isize;
            if d > 0.0 {
                (stride, ((cell + 1) as f64 - p) * inv, inv)
            } else if d < 0.0 {
                (-stride, (cell as f64 - p) * inv, -inv)
            } else {
                (0, f64::INFINITY, f64::INFINITY)
            }
        };
        let (step_c, mut next_x, delta_x) = axis(spot.x, dx, inv_x, spot.col, 1);
        let (step_r, mut next_y, delta_y) = axis(spot.y, dy, inv_y, spot.row, self.clear.width);
        let mut cell = spot.cell;
        loop {
            let t = if next_x < next_y {
                cell = cell.wrapping_add_signed(step_c);
                let t = next_x;
                next_x += delta_x;
                t
            } else {
                cell = cell.wrapping_add_signed(step_r);
                let t = next_y;
                next_y += delta_y;
                t
            };
            if t >= max {
                return max;
            }
            if self.clear.at(cell) == 0 {
                return t;
            }
        }
    }
}

/// `x.floor()` as an integer, without the library call `floor` is on the x86-64 baseline (no
/// SSE4.1 rounding instruction): the simulator floors a coordinate several times a step. Exact for
/// every value that fits an `isize`.
#[inline]
fn floor(x: f64) -> isize {
    let i = x as isize;
    i - isize::from((i as f64) > x)
}

/// The distance from point `(x, y)` to the unit square with top-left corner `(x0, y0)`.
#[inline]
fn distance_to_square(x: f64, y: f64, x0: f64, y0: f64) -> f64 {
    let ex = (x0 - x).max(x - (x0 + 1.0)).max(0.0);
    let ey = (y0 - y).max(y - (y0 + 1.0)).max(0.0);
    ex.hypot(ey)
}

/// A move's ray: from the disc's centre along its unit heading, with the components' reciprocals.
#[derive(Debug, Clone, Copy)]
struct Ray {
    x: f64,
    y: f64,
    dx: f64,
    dy: f64,
    inv_x: f64,
    inv_y: f64,
}

/// How close to tangent a move may be and still slide, rather than touch: far above rounding
/// (1e-14 on a 40 x 60 map), far below a real approach or the contact skin.
const GRAZE: f64 = 1e-12;

/// When a disc of radius `r` at `(x, y)` moving along the unit vector `(dx, dy)` first touches the
/// unit square with top-left corner `(x0, y0)`: the time (distance travelled) at which the ray from
/// the centre enters the square grown by `r` (a rounded square); `None` if it never does. A disc
/// already within `r` of the square touches it now (`Some(0)`) when moving closer, and never when
/// moving along or away (its distance to a convex square then never falls).
///
/// The rounded square is the box grown by `r` along both axes, minus its corners beyond the quarter
/// circles of radius `r` around the square's corners (Ericson, *Real-Time Collision Detection*,
/// 5.5.7). Where the ray enters the box in a corner region, it can only meet the shape on that
/// corner's circle: leaving the corner region into a side region crosses a segment within `r` of
/// the corner, inside the circle.
#[inline]
fn contact_time(ray: &Ray, x0: f64, y0: f64, r: f64) -> Option<f64> {
    let Ray {
        x,
        y,
        dx,
        dy,
        inv_x,
        inv_y,
    } = *ray;
    let (x1, y1) = (x0 + 1.0, y0 + 1.0);
    let (qx, qy) = (x.clamp(x0, x1), y.clamp(y0, y1));
    let (ex, ey) = (x - qx, y - qy);
    if ex * ex + ey * ey < r * r {
        // Rounding leaves a sliding disc's distance a few 1e-16 either side of `r`: only a move
        // clearly into the square (headings are whole degrees, so a real approach has a
        // component of at least sin 1 degree) counts.
        return (ex * dx + ey * dy < -GRAZE).then_some(0.0);
    }
    // The slab test against the grown box. Sliding along a face at distance `r` (the disc
    // touching a wall of several squares) is no contact, nor with the next square's corner.
    let slab = |p: f64, d: f64, inv: f64, lo: f64, hi: f64| -> Option<(f64, f64)> {
        if d == 0.0 {
            return (p > lo + GRAZE && p < hi - GRAZE)
                .then_some((f64::NEG_INFINITY, f64::INFINITY));
        }
        let (a, b) = ((lo - p) * inv, (hi - p) * inv);
        Some((a.min(b), a.max(b)))
    };
    let (ax, bx) = slab(x, dx, inv_x, x0 - r, x1 + r)?;
    let (ay, by) = slab(y, dy, inv_y, y0 - r, y1 + r)?;
    let (enter, exit) = (ax.max(ay).max(0.0), bx.min(by));
    // A ray that only touches the box's boundary (leaving it, or along it) meets nothing.
    if exit - enter < GRAZE {
        return None;
    }
    let (px, py) = (x + dx * enter, y + dy * enter);
    let corner_x = if px < x0 {
        Some(x0)
    } else if px > x1 {
        Some(x1)
    } else {
        None
    };
    let corner_y = if py < y0 {
        Some(y0)
    } else if py > y1 {
        Some(y1)
    } else {
        None
    };
    let (Some(cx), Some(cy)) = (corner_x, corner_y) else {
        return Some(enter);
    };
    // |c + t d - k|^2 = r^2 with |d| = 1: t^2 + 2 b t + c = 0.
    let (fx, fy) = (x - cx, y - cy);
    let b = fx * dx + fy * dy;
    let c = fx * fx + fy * fy - r * r;
    let disc = b * b - c;
    // A graze (the ray tangent to the circle, to rounding) would enter the disc by at most
    // `half_chord^2 / 2r`, below 1e-13 cells: within the contact skin, so no contact.
    if disc < 0.0 || disc.sqrt() < 1e-7 {
        return None;
    }
    let t = -b - disc.sqrt();
    (t >= 0.0).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Pos, RandomMapParams};
    use proptest::prelude::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn room() -> Map {
        // 6 x 8, walled, one pillar at (2, 4).
        let mut m = Map::walled("room", 6, 8).unwrap();
        let mut cells = m.obstacles().to_vec();
        cells[2 * 8 + 4] = true;
        m = Map::new("room", 6, 8, cells, None).unwrap();
        m
    }

    fn plane(map: &Map) -> Plane<'_> {
        Plane::new(map, PlaneSettings::default()).unwrap()
    }

    #[test]
    fn actions_are_coded_forward_left_right_stand() {
        let a = PlaneSettings::default().actions();
        assert_eq!(a.count(), 10);
        assert_eq!(
            a.names(),
            [
                "forward",
                "rotate_left_15",
                "rotate_left_45",
                "rotate_left_90",
                "rotate_left_180",
                "rotate_right_15",
                "rotate_right_45",
                "rotate_right_90",
                "rotate_right_180",
                "stand"
            ]
        );
        assert_eq!(a.motion(Action::new(0)), Motion::Forward);
        assert_eq!(a.motion(a.left(90).unwrap()), Motion::Rotate(90));
        assert_eq!(a.motion(a.right(15).unwrap()), Motion::Rotate(-15));
        assert_eq!(a.motion(a.stand()), Motion::Stand);
        assert_eq!(a.left(30), None);
        assert_eq!(PlaneActions::from_names(&a.names()).unwrap(), a);
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert!(PlaneActions::from_names(&names(&["forward", "stand"])).is_err());
        assert!(
            PlaneActions::from_names(&names(&[
                "forward",
                "rotate_left_30",
                "rotate_right_30",
                "stand"
            ]))
            .is_ok()
        );
        assert!(
            PlaneActions::from_names(&names(&[
                "forward",
                "rotate_left_30",
                "rotate_right_45",
                "stand"
            ]))
            .is_err()
        );
        assert!(
            PlaneActions::from_names(&names(&["up", "down", "left", "right", "stand"])).is_err()
        );
    }

    #[test]
    fn settings_are_checked() {
        let with = |f: fn(&mut PlaneSettings)| {
            let mut s = PlaneSettings::default();
            f(&mut s);
            s.check()
        };
        assert!(with(|_| {}).is_ok());
        assert!(with(|s| s.radius = 0.5).is_err());
        assert!(with(|s| s.radius = f64::NAN).is_err());
        assert!(with(|s| s.step = 0.0).is_err());
        assert!(with(|s| s.angles = vec![]).is_err());
        assert!(with(|s| s.angles = vec![15, 15]).is_err());
        assert!(with(|s| s.angles = vec![181]).is_err());
        assert!(with(|s| s.angles = (1..=8).collect()).is_err());
        assert!(with(|s| s.angles = (1..=7).collect()).is_ok());
    }

    #[test]
    fn a_free_move_goes_one_step_and_a_wall_stops_the_disc_at_contact() {
        let map = room();
        let p = plane(&map);
        // From the centre of (1, 1) heading right: free for a step.
        let start = Pose::at_cell(Pos::new(1, 1), Heading::RIGHT);
        let m = p.apply(start, PlaneActions::FORWARD);
        assert_eq!(m.pose, Pose::new(1.75, 1.5, Heading::RIGHT));
        assert_eq!(m.bump, Bump::NONE);
        // Heading up from (1.5, 1.5): the wall's face is y = 1, contact at y = 1 + r (+ skin).
        let up = Pose::new(1.5, 1.5, Heading::UP);
        let m = p.apply(up, PlaneActions::FORWARD);
        assert!(
            (m.pose.y - (1.35 + CONTACT_SKIN)).abs() < 1e-12,
            "{}",
            m.pose
        );
        assert_eq!(m.pose.x, 1.5);
        assert_eq!(
            m.bump,
            Bump {
                front: true,
                ..Bump::NONE
            }
        );
        // Pressing on: no motion, the bumper fires again.
        let again = p.apply(m.pose, PlaneActions::FORWARD);
        assert_eq!(again.pose, m.pose);
        assert!(again.bump.front);
        // Moving away from the wall is free.
        let down = Pose {
            heading: Heading::DOWN,
            ..m.pose
        };
        assert!(!p.apply(down, PlaneActions::FORWARD).bump.any());
    }

    #[test]
    fn a_disc_meets_a_corner_on_its_circle_and_the_side_bumper_fires() {
        let map = room();
        let p = plane(&map);
        // The pillar is the square [4, 5] x [2, 3]. Heading right along y = 1.9: the disc
        // (r = 0.35) meets the pillar's corner (4, 2) where (x - 4)^2 + 0.1^2 = r^2.
        let pose = Pose::new(3.0, 1.9, Heading::RIGHT);
        let mut m = p.apply(pose, PlaneActions::FORWARD);
        for _ in 0..8 {
            m = p.apply(m.pose, PlaneActions::FORWARD);
        }
        let r = 0.35 + CONTACT_SKIN;
        let expected = 4.0 - (r * r - 0.01f64).sqrt();
        assert!((m.pose.x - expected).abs() < 1e-12, "{}", m.pose);
        // The corner is ahead and to the right (y grows downwards): bearing atan(0.1 / 0.335),
        // about 16.6 degrees: the front bumper.
        assert!(
            m.bump.front && !m.bump.left && !m.bump.right,
            "{:?}",
            m.bump
        );
        // Along y = 1.72 the contact is further right: 0.28 / 0.21 is about 53 degrees.
        let mut m = p.apply(Pose::new(3.0, 1.72, Heading::RIGHT), PlaneActions::FORWARD);
        for _ in 0..8 {
            m = p.apply(m.pose, PlaneActions::FORWARD);
        }
        assert!(m.bump.right && !m.bump.front, "{:?}", m.bump);
        // Passing above the corner by more than r: never touches.
        let m = p.apply(Pose::new(3.9, 1.6, Heading::RIGHT), PlaneActions::FORWARD);
        assert!(!m.bump.any());
        assert_eq!(m.pose.x, 4.15);
    }

    #[test]
    fn a_long_step_does_not_tunnel_through_a_thin_wall() {
        // A one-cell wall at column 4 of a 3 x 9 corridor; a step of 10 cells.
        let mut cells = Map::walled("c", 3, 9).unwrap().obstacles().to_vec();
        cells[9 + 4] = true;
        let map = Map::new("c", 3, 9, cells, None).unwrap();
        let settings = PlaneSettings {
            step: 10.0,
            ..PlaneSettings::default()
        };
        let p = Plane::new(&map, settings).unwrap();
        let m = p.apply(Pose::new(1.5, 1.5, Heading::RIGHT), PlaneActions::FORWARD);
        assert!((m.pose.x - (4.0 - 0.35 - CONTACT_SKIN)).abs() < 1e-12);
        assert!(m.bump.front);
    }

    #[test]
    fn floor_matches_the_library_floor() {
        for x in [
            0.0,
            -0.0,
            0.5,
            1.0,
            1.5,
            -0.5,
            -1.0,
            -1.5,
            39.999999999,
            1e-300,
            -1e-300,
        ] {
            assert_eq!(floor(x), x.floor() as isize, "{x}");
        }
    }

    #[test]
    fn clearance_is_the_chebyshev_distance_to_the_nearest_obstacle() {
        let map = room();
        let c = Clearance::new(&map);
        let at = |r: isize, col: isize| c.at(c.index(r, col));
        assert_eq!(at(0, 0), 0);
        assert_eq!(at(1, 1), 1);
        // (2, 2): the wall is 2 away, the pillar at (2, 4) 2 away.
        assert_eq!(at(2, 2), 2);
        assert_eq!(at(2, 4), 0);
        assert_eq!(at(3, 4), 1);
        // Off the grid is obstacle: the ring, and past it.
        for (r, col) in [(-1, -1), (-1, 3), (6, 8), (2, 8), (-2, 0), (9, 9)] {
            assert_eq!(at(r, col), 0, "({r}, {col})");
        }
        // Brute force over every cell, with and without border walls (then the nearest
        // obstacle can be off the grid).
        let open = Map::new("open", 5, 7, (0..35).map(|i| i == 17).collect(), None).unwrap();
        for map in [room(), open] {
            let c = Clearance::new(&map);
            let (rows, cols) = (map.rows() as isize, map.cols() as isize);
            for r in 0..rows {
                for col in 0..cols {
                    let brute = (-1..=rows)
                        .flat_map(|rr| (-1..=cols).map(move |cc| (rr, cc)))
                        .filter(|&(rr, cc)| map.is_obstacle_at(rr, cc))
                        .map(|(rr, cc)| (rr - r).abs().max((cc - col).abs()))
                        .min()
                        .unwrap() as u8;
                    assert_eq!(c.at(c.index(r, col)), brute, "{} ({r}, {col})", map.name());
                }
            }
        }
    }

    #[test]
    fn rays_measure_to_the_first_obstacle_by_hand() {
        let map = room();
        let p = plane(&map);
        assert!((p.ray(1.5, 1.5, Heading::RIGHT, 10.0) - 5.5).abs() < 1e-12);
        assert!((p.ray(1.5, 1.5, Heading::UP, 10.0) - 0.5).abs() < 1e-12);
        assert!((p.ray(1.5, 1.5, Heading::DOWN, 10.0) - 3.5).abs() < 1e-12);
        assert_eq!(p.ray(1.5, 1.5, Heading::DOWN, 2.0), 2.0);
        // 45 degrees up-right from (1.5, 1.5) meets the wall row y = 1 at x = 2: distance
        // 0.5 * sqrt(2).
        let d = p.ray(1.5, 1.5, Heading::new(45), 10.0);
        assert!((d - 0.5 * 2f64.sqrt()).abs() < 1e-12, "{d}");
    }

    /// A ray never looks at the cell it starts in, and every cell off the grid is an obstacle:
    /// from the ring round the grid it can enter the grid, from beyond it stops at its first line.
    #[test]
    fn rays_from_off_the_grid_stop_at_the_first_cell_off_it() {
        // 5 x 7, no border walls, one obstacle at (2, 3).
        let open = Map::new("open", 5, 7, (0..35).map(|i| i == 17).collect(), None).unwrap();
        let p = plane(&open);
        assert_eq!(p.ray(-0.5, 2.5, Heading::RIGHT, 10.0), 3.5);
        assert_eq!(p.ray(7.5, 2.5, Heading::LEFT, 10.0), 3.5);
        assert_eq!(p.ray(-1.5, 2.5, Heading::RIGHT, 10.0), 0.5);
        assert_eq!(p.ray(-40.5, 2.5, Heading::RIGHT, 10.0), 0.5);
        assert_eq!(p.ray(-40.5, 2.5, Heading::RIGHT, 0.25), 0.25);
        assert_eq!(p.ray(3.5, 1e9 + 0.5, Heading::UP, 10.0), 0.5);
        assert_eq!(p.ray(0.5, 0.5, Heading::UP, 10.0), 0.5);
    }

    /// Marches along the ray in steps of `h`: the first sample inside an obstacle square.
    fn brute_ray(map: &Map, x: f64, y: f64, heading: Heading, max: f64, h: f64) -> f64 {
        let (dx, dy) = heading.unit();
        let mut t = 0.0;
        while t < max {
            let (px, py) = (x + dx * t, y + dy * t);
            if map.is_obstacle_at(py.floor() as isize, px.floor() as isize) {
                return t;
            }
            t += h;
        }
        max
    }

    fn random_map(seed: u64) -> Map {
        let params = RandomMapParams {
            rects: (seed % 4) as usize,
            ..RandomMapParams::default()
        };
        params.generate(seed).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The exact ray agrees with a sampler marching in steps of 1e-4 (to within its step).
        #[test]
        fn rays_agree_with_a_brute_force_sampler(seed in 0u64..1000, fx in 0.0f64..1.0, fy in 0.0f64..1.0, deg in 0i64..360) {
            let map = random_map(seed);
            let free: Vec<Pos> = (0..map.rows() * map.cols()).map(|i| map.pos_of(i)).filter(|&q| !map.is_obstacle(q)).collect();
            let cell = free[(seed as usize * 7919) % free.len()];
            let (x, y) = (f64::from(cell.col) + fx, f64::from(cell.row) + fy);
            let p = plane(&map);
            let exact = p.ray(x, y, Heading::new(deg), 6.0);
            let brute = brute_ray(&map, x, y, Heading::new(deg), 6.0, 1e-4);
            prop_assert!(exact <= brute + 1e-9 && brute - exact <= 1e-4 + 1e-9, "exact {exact}, brute {brute}");
            // The fast paths' bound never exceeds the true distance to the nearest obstacle.
            let bound = p.free_around(x, y);
            let nearest = p.clearance(Pose::new(x, y, Heading::RIGHT));
            prop_assert!(bound <= nearest + 1e-12, "bound {bound}, nearest {nearest}");
        }
    }

    /// The robot never overlaps an obstacle: 10^6 random actions over 20 random maps.
    #[test]
    fn the_disc_never_overlaps_an_obstacle_over_a_million_random_steps() {
        let mut rng = ChaCha8Rng::seed_from_u64(12);
        for m in 0..20 {
            let map = random_map(100 + m);
            let settings = PlaneSettings {
                radius: rng.random_range(0.05..0.49),
                step: [0.05, 0.25, 0.7, 3.0][m as usize % 4],
                ..PlaneSettings::default()
            };
            let p = Plane::new(&map, settings).unwrap();
            let mut pose = p.start().unwrap();
            let count = p.actions().count() as u8;
            for _ in 0..50_000 {
                // Forward half of the time, so that walls are met often.
                let a = if rng.random_bool(0.5) {
                    PlaneActions::FORWARD
                } else {
                    Action::new(rng.random_range(0..count))
                };
                let moved = p.apply(pose, a);
                assert!(
                    p.is_clear(moved.pose),
                    "map {m}: {} -> {} overlaps (clearance {})",
                    pose,
                    moved.pose,
                    p.clearance(moved.pose)
                );
                if moved.bump.any() {
                    // At contact: within the skin (and rounding) of the radius.
                    assert!(p.clearance(moved.pose) < p.settings().radius + 1e-6);
                }
                pose = moved.pose;
            }
        }
    }
}
