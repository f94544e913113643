//! The continuous world's sensors, as schemas: `bump` (which bumpers the last move fired), `rays`
//! (range rays relative to the heading, each binned `near`, `mid` or `far`) and `compass` (the heading
//! in eight sectors). A sensor is any non-empty combination, named like `bump,rays`.

use super::{Bump, Heading, Plane, Pose};
use crate::error::{Error, Result};
use crate::world::{Feature, Perception, Schema};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// The range rays: how many, over which arc, and the two distances that bin them. A ray's reading is
/// the gap between the robot's edge and the first obstacle along it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Rays {
    /// The number of rays, 1 to 9.
    pub count: usize,
    /// The rays are spread evenly from `spread` degrees to the right to `spread` to the left of the
    /// heading (one ray: straight ahead), rounded to whole degrees; `0..=180`.
    pub spread: u16,
    /// A gap below `near` cells reads `near`.
    pub near: f64,
    /// A gap below `far` (and at least `near`) reads `mid`; any other `far`.
    pub far: f64,
}

impl Default for Rays {
    fn default() -> Rays {
        Rays {
            count: 5,
            spread: 90,
            near: 0.5,
            far: 1.5,
        }
    }
}

impl Rays {
    /// The three readings, in code order.
    pub const VALUES: [&'static str; 3] = ["near", "mid", "far"];

    fn check(&self) -> Result<()> {
        let bad = |what: String| Err(Error::Invalid(format!("rays: {what}")));
        if !(1..=9).contains(&self.count) {
            return bad(format!("{} rays: expected 1 to 9", self.count));
        }
        if self.spread > 180 {
            return bad(format!("spread {}: expected 0..=180 degrees", self.spread));
        }
        if !(self.near > 0.0 && self.far > self.near && self.far.is_finite()) {
            return bad(format!(
                "near {} and far {}: expected 0 < near < far, finite",
                self.near, self.far
            ));
        }
        let offsets = self.offsets();
        if offsets.windows(2).any(|w| w[0] == w[1]) {
            return bad(format!(
                "{} rays over {} degrees repeat an angle: widen the spread",
                self.count, self.spread
            ));
        }
        Ok(())
    }

    /// Each ray's angle from the heading in whole degrees, right (negative) to left.
    pub fn offsets(&self) -> Vec<i32> {
        let (k, s) = (self.count as i64, i64::from(self.spread));
        if k == 1 {
            return vec![0];
        }
        // Rounded to the nearest degree, halves away from zero, so the list is symmetric.
        (0..k)
            .map(|i| {
                let num = s * (2 * i - (k - 1));
                let den = k - 1;
                let q = (2 * num.abs() + den) / (2 * den);
                (q * num.signum()) as i32
            })
            .collect()
    }

    /// The feature name of the ray at `offset`: `ray_front`, `ray_left45`, `ray_right90`.
    pub fn feature_name(offset: i32) -> String {
        match offset {
            0 => "ray_front".to_owned(),
            o if o > 0 => format!("ray_left{o}"),
            o => format!("ray_right{}", -o),
        }
    }
}

/// A sensor of the continuous world: any non-empty combination of the three parts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlaneSensor {
    /// `bump_left, bump_front, bump_right`: the bumpers the move that led here fired.
    pub bump: bool,
    /// The range rays, when the sensor has them.
    pub rays: Option<Rays>,
    /// `compass`: the heading in eight sectors of 45 degrees, `e` centred on `right`.
    pub compass: bool,
}

impl Default for PlaneSensor {
    /// `bump,rays`: what the built-in strategies act on.
    fn default() -> PlaneSensor {
        PlaneSensor {
            bump: true,
            rays: Some(Rays::default()),
            compass: false,
        }
    }
}

/// The compass's sector names, counter-clockwise from `e`.
pub const COMPASS: [&str; 8] = ["e", "ne", "n", "nw", "w", "sw", "s", "se"];

/// The bumpers' feature names, in code order.
pub const BUMPERS: [&str; 3] = ["bump_left", "bump_front", "bump_right"];

impl PlaneSensor {
    pub fn check(&self) -> Result<()> {
        if !self.bump && self.rays.is_none() && !self.compass {
            return Err(Error::Invalid(
                "a continuous sensor needs at least one of bump, rays, compass".into(),
            ));
        }
        self.rays.as_ref().map_or(Ok(()), Rays::check)
    }

    /// The sensor's name: its parts joined by commas (`bump,rays`).
    pub fn name(&self) -> String {
        let parts = [
            (self.bump, "bump"),
            (self.rays.is_some(), "rays"),
            (self.compass, "compass"),
        ];
        let names: Vec<&str> = parts.iter().filter(|p| p.0).map(|p| p.1).collect();
        names.join(",")
    }

    /// The schema of the traces this sensor records, with the action names of the world.
    pub fn schema(&self, plane_actions: &super::PlaneActions) -> Result<Schema> {
        self.check()?;
        let bits = ["0", "1"];
        let mut features = Vec::new();
        if self.bump {
            features.extend(BUMPERS.iter().map(|n| Feature::new(*n, &bits)));
        }
        if let Some(rays) = &self.rays {
            features.extend(
                rays.offsets()
                    .into_iter()
                    .map(|o| Feature::new(Rays::feature_name(o), &Rays::VALUES)),
            );
        }
        if self.compass {
            features.push(Feature::new("compass", &COMPASS));
        }
        Schema::new(
            format!("plane:{}", self.name()),
            features,
            plane_actions.names(),
        )
    }

    /// The sensor whose schema has exactly these feature names, in this order (ray count and
    /// spread read from the ray names; the bins, which the names do not tell, the default ones).
    pub fn from_feature_names(names: &[&str]) -> Option<PlaneSensor> {
        let mut rest = names;
        let bump = rest.starts_with(&BUMPERS);
        if bump {
            rest = &rest[3..];
        }
        let compass = rest.last() == Some(&"compass");
        if compass {
            rest = &rest[..rest.len() - 1];
        }
        let rays = if rest.is_empty() {
            None
        } else {
            let offsets: Vec<i32> = rest
                .iter()
                .map(|n| match n.strip_prefix("ray_")? {
                    "front" => Some(0),
                    o => match (o.strip_prefix("left"), o.strip_prefix("right")) {
                        (Some(a), _) => a.parse::<i32>().ok().filter(|&a| a > 0),
                        (_, Some(a)) => a.parse::<i32>().ok().filter(|&a| a > 0).map(|a| -a),
                        _ => None,
                    },
                })
                .collect::<Option<_>>()?;
            let rays = Rays {
                count: offsets.len(),
                spread: u16::try_from(offsets.iter().map(|o| o.abs()).max()?).ok()?,
                ..Rays::default()
            };
            (rays.check().is_ok() && rays.offsets() == offsets).then_some(rays)
        };
        let sensor = PlaneSensor {
            bump,
            rays,
            compass,
        };
        sensor.check().is_ok().then_some(sensor)
    }

    /// The compass sector of a heading: 0 (`e`) for headings within 22.5 degrees of `right`, then
    /// counter-clockwise (a heading of exactly 22.5 is not whole, so no heading is on a border).
    #[inline]
    pub fn sector(h: Heading) -> u32 {
        (u32::from(h.degrees()) * 2 + 45) / 90 % 8
    }

    /// What the robot at `pose` perceives, having fired `bump` on the move that brought it there
    /// (see [`Perceiver`], for many steps).
    pub fn perceive(&self, plane: &Plane<'_>, pose: Pose, bump: Bump) -> Perception {
        self.perceiver().perceive(plane, pose, bump)
    }

    /// The sensor with its ray angles worked out once, for a run of many steps.
    pub fn perceiver(&self) -> Perceiver {
        let rays = self.rays.as_ref();
        Perceiver {
            bump: self.bump,
            offsets: rays.map(Rays::offsets).unwrap_or_default(),
            bins: rays.map_or((0.0, 0.0), |r| (r.near, r.far)),
            compass: self.compass,
        }
    }
}

/// A [`PlaneSensor`] ready to read many steps.
#[derive(Debug, Clone)]
pub struct Perceiver {
    bump: bool,
    offsets: Vec<i32>,
    bins: (f64, f64),
    compass: bool,
}

impl Perceiver {
    /// The perception at `pose` after a move that fired `bump`; the code is the schema's (first
    /// feature most significant).
    #[inline]
    pub fn perceive(&self, plane: &Plane<'_>, pose: Pose, bump: Bump) -> Perception {
        let mut code = 0u32;
        if self.bump {
            code = u32::from(bump.left) << 2 | u32::from(bump.front) << 1 | u32::from(bump.right);
        }
        if !self.offsets.is_empty() {
            let radius = plane.settings().radius;
            let (near, far) = self.bins;
            let reach = radius + far;
            let spot = plane.spot(pose.x, pose.y);
            for &o in &self.offsets {
                let gap = plane.ray_from(&spot, pose.heading.turned(o), reach) - radius;
                code = code * 3 + u32::from(gap >= near) + u32::from(gap >= far);
            }
        }
        if self.compass {
            code = code * 8 + PlaneSensor::sector(pose.heading);
        }
        Perception::new(code)
    }
}

impl fmt::Display for PlaneSensor {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name())
    }
}

impl FromStr for PlaneSensor {
    type Err = Error;

    /// Parts separated by commas, each once: `bump`, `rays` (default rays), `compass`.
    fn from_str(s: &str) -> Result<PlaneSensor> {
        let mut sensor = PlaneSensor {
            bump: false,
            rays: None,
            compass: false,
        };
        for part in s.split(',').map(str::trim) {
            let seen = match part {
                "bump" => std::mem::replace(&mut sensor.bump, true),
                "rays" => sensor.rays.replace(Rays::default()).is_some(),
                "compass" => std::mem::replace(&mut sensor.compass, true),
                other => {
                    return Err(Error::Invalid(format!(
                        "unknown continuous sensor part '{other}': expected bump, rays or compass, \
                         separated by commas"
                    )));
                }
            };
            if seen {
                return Err(Error::Invalid(format!(
                    "continuous sensor '{s}' names '{part}' twice"
                )));
            }
        }
        sensor.check()?;
        Ok(sensor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::Map;
    use crate::world::plane::PlaneSettings;

    #[test]
    fn offsets_are_even_symmetric_and_whole() {
        let rays = |count, spread| Rays {
            count,
            spread,
            ..Rays::default()
        };
        assert_eq!(rays(5, 90).offsets(), [-90, -45, 0, 45, 90]);
        assert_eq!(rays(1, 90).offsets(), [0]);
        assert_eq!(rays(2, 30).offsets(), [-30, 30]);
        assert_eq!(rays(4, 90).offsets(), [-90, -30, 30, 90]);
        // 7 over +-50: 16.67 steps, rounded.
        assert_eq!(rays(7, 50).offsets(), [-50, -33, -17, 0, 17, 33, 50]);
        assert!(rays(9, 2).check().is_err());
    }

    #[test]
    fn parse_name_and_schema() {
        let s: PlaneSensor = "bump,rays".parse().unwrap();
        assert_eq!(s, PlaneSensor::default());
        assert_eq!(s.name(), "bump,rays");
        let actions = PlaneSettings::default().actions();
        let schema = s.schema(&actions).unwrap();
        assert_eq!(schema.perception_count(), 8 * 243);
        let names: Vec<&str> = schema.features().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "bump_left",
                "bump_front",
                "bump_right",
                "ray_right90",
                "ray_right45",
                "ray_front",
                "ray_left45",
                "ray_left90"
            ]
        );
        assert_eq!(schema.action_count(), 10);
        let full: PlaneSensor = "compass, bump ,rays".parse().unwrap();
        assert_eq!(
            full.schema(&actions).unwrap().perception_count(),
            8 * 243 * 8
        );
        assert!("bump,bump".parse::<PlaneSensor>().is_err());
        assert!("sonar".parse::<PlaneSensor>().is_err());
        assert!("".parse::<PlaneSensor>().is_err());
    }

    #[test]
    fn a_sensor_is_told_by_its_feature_names() {
        let actions = PlaneSettings::default().actions();
        for text in [
            "bump",
            "rays",
            "compass",
            "bump,rays",
            "bump,compass",
            "bump,rays,compass",
        ] {
            let sensor: PlaneSensor = text.parse().unwrap();
            let schema = sensor.schema(&actions).unwrap();
            let names: Vec<&str> = schema.features().iter().map(|f| f.name.as_str()).collect();
            assert_eq!(
                PlaneSensor::from_feature_names(&names),
                Some(sensor),
                "{text}"
            );
        }
        let seven = PlaneSensor {
            rays: Some(Rays {
                count: 7,
                spread: 60,
                ..Rays::default()
            }),
            ..PlaneSensor::default()
        };
        let schema = seven.schema(&actions).unwrap();
        let names: Vec<&str> = schema.features().iter().map(|f| f.name.as_str()).collect();
        assert_eq!(PlaneSensor::from_feature_names(&names), Some(seven));
        for bad in [
            &["up", "down"][..],
            &["ray_front", "ray_front"],
            &["ray_left45", "ray_front"],
            &["bump_left", "bump_front"],
            &["ray_right0"],
            &[],
        ] {
            assert_eq!(PlaneSensor::from_feature_names(bad), None, "{bad:?}");
        }
    }

    #[test]
    fn compass_sectors_by_hand() {
        let sector = |d| PlaneSensor::sector(Heading::new(d));
        assert_eq!(sector(0), 0);
        assert_eq!(sector(22), 0);
        assert_eq!(sector(23), 1);
        assert_eq!(sector(90), 2);
        assert_eq!(sector(337), 7);
        assert_eq!(sector(338), 0);
        assert_eq!(sector(359), 0);
    }

    #[test]
    fn a_perception_by_hand_matches_the_schema_encoding() {
        // A 5 x 5 walled room; the robot at the centre of (2, 2) heading up.
        let map = Map::walled("room", 5, 5).unwrap();
        let plane = Plane::new(&map, PlaneSettings::default()).unwrap();
        let pose = Pose::at_cell(crate::world::Pos::new(2, 2), Heading::UP);
        let sensor: PlaneSensor = "bump,rays,compass".parse().unwrap();
        let bump = Bump {
            left: true,
            ..Bump::NONE
        };
        let x = sensor.perceive(&plane, pose, bump);
        // Every ray: centre to wall face 1.5 along the axes (gap 1.15: mid); along the diagonals
        // 1.5 * sqrt(2) = 2.12 (gap 1.77: far). Compass: n.
        let schema = sensor.schema(plane.actions()).unwrap();
        let expected = schema.encode(&[1, 0, 0, 1, 2, 1, 2, 1, 2]);
        assert_eq!(x, expected, "{}", schema.perception_text(x));
    }
}
