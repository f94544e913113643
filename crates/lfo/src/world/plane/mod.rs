//! The continuous world (`docs/continuous.md`): the same maps as a plane, a disc-shaped robot with a
//! real position and a heading, and actions that move it forward or rotate it.
//!
//! Coordinates are in cells: `x` along the columns (right), `y` along the rows (down), so cell
//! `(row, col)` is the unit square `[col, col + 1) x [row, row + 1)` and its centre is
//! `(col + 0.5, row + 0.5)`. A heading is a whole number of degrees counter-clockwise from `right`
//! as the map is drawn (90 is `up`), so rotating by any set of angles and back returns it exactly.

mod motion;
mod sensor;

pub use motion::{Bump, CONTACT_SKIN, Motion, Moved, Plane, PlaneActions, PlaneSettings};
pub use sensor::{BUMPERS, COMPASS, Perceiver, PlaneSensor, Rays};

use serde::{Deserialize, Serialize};
use std::fmt;

/// A heading: whole degrees in `0..360`, counter-clockwise from `right` (`0`) with `up` at `90`.
///
/// Whole degrees keep rotation exact: 24 turns of 15 degrees give back the heading bit for bit,
/// which floating-point angles would not.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize,
)]
pub struct Heading(u16);

impl Heading {
    pub const RIGHT: Heading = Heading(0);
    pub const UP: Heading = Heading(90);
    pub const LEFT: Heading = Heading(180);
    pub const DOWN: Heading = Heading(270);

    /// The heading of `degrees`, taken modulo 360 (negative angles too).
    pub fn new(degrees: i64) -> Heading {
        Heading(degrees.rem_euclid(360) as u16)
    }

    /// The heading in degrees, `0..360`.
    #[inline]
    pub fn degrees(self) -> u16 {
        self.0
    }

    /// The heading turned by `degrees` (positive: counter-clockwise, to the robot's left).
    #[inline]
    pub fn turned(self, degrees: i32) -> Heading {
        let d = i32::from(self.0) + degrees;
        // The simulator turns every ray by its offset each step: skip the division when one
        // wrap does.
        Heading(if (0..360).contains(&d) {
            d
        } else if (-360..0).contains(&d) {
            d + 360
        } else if (360..720).contains(&d) {
            d - 360
        } else {
            d.rem_euclid(360)
        } as u16)
    }

    /// The unit vector of the heading in map coordinates `(dx, dy)` (`y` grows downwards).
    ///
    /// Reduced to the first quadrant first, so that the four axis headings are exact (`sin` of
    /// `pi` in floating point is not zero): a robot heading `up` keeps its `x` bit for bit.
    pub fn unit(self) -> (f64, f64) {
        let (s, c) = f64::from(self.0 % 90).to_radians().sin_cos();
        let (cos, sin) = match self.0 / 90 {
            0 => (c, s),
            1 => (-s, c),
            2 => (-c, -s),
            _ => (s, -c),
        };
        (cos, -sin)
    }
}

impl fmt::Display for Heading {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// Where the robot is: the centre of its disc in cells, and its heading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub x: f64,
    pub y: f64,
    pub heading: Heading,
}

impl Pose {
    pub fn new(x: f64, y: f64, heading: Heading) -> Pose {
        Pose { x, y, heading }
    }

    /// The robot at the centre of cell `p`, heading `heading`.
    pub fn at_cell(p: super::Pos, heading: Heading) -> Pose {
        Pose::new(f64::from(p.col) + 0.5, f64::from(p.row) + 0.5, heading)
    }

    /// The cell the centre is in (`None` off the grid's non-negative quadrant).
    pub fn cell(&self) -> Option<super::Pos> {
        (self.x >= 0.0 && self.y >= 0.0 && self.x.is_finite() && self.y.is_finite())
            .then(|| super::Pos::new(self.y as u32, self.x as u32))
    }
}

impl fmt::Display for Pose {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {}, {}°)", self.x, self.y, self.heading)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotating_by_any_angles_summing_to_a_turn_returns_the_heading_exactly() {
        for start in [0, 1, 89, 90, 359] {
            let h = Heading::new(start);
            let mut turned = h;
            for _ in 0..24 {
                turned = turned.turned(15);
            }
            assert_eq!(turned, h);
            let mut turned = h;
            for a in [45, 90, 180, 45, -15, 15] {
                turned = turned.turned(a);
            }
            assert_eq!(turned, h);
        }
        assert_eq!(Heading::new(-90), Heading::DOWN);
        assert_eq!(Heading::new(450), Heading::UP);
    }

    #[test]
    fn headings_point_the_way_the_map_is_drawn() {
        assert_eq!(Heading::RIGHT.unit(), (1.0, 0.0));
        assert_eq!(Heading::UP.unit(), (0.0, -1.0));
        assert_eq!(Heading::LEFT.unit(), (-1.0, 0.0));
        assert_eq!(Heading::DOWN.unit(), (0.0, 1.0));
        for d in 0..360i32 {
            let (dx, dy) = Heading::new(i64::from(d)).unit();
            let (s, c) = f64::from(d).to_radians().sin_cos();
            assert!((dx - c).abs() < 1e-15 && (dy + s).abs() < 1e-15, "{d}");
        }
    }
}
