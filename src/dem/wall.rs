//! Walls: the tank floor and sides, the barge side walls and the barge bottom.
//!
//! A wall is an immovable partner of infinite radius for the contact law (docs/model.md §1.1): a grain of
//! radius r whose centre is at distance s from the wall overlaps it by δ = r − s, with the normal from
//! the grain centre towards the nearest wall point. Half-planes (tank) hold a grain however deep it
//! presses; segments (barge) are thin plates touched from either side or at their ends.

use crate::math::{Real, Vector};

/// Shape of a wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallShape {
    /// Solid half-plane: the fluid/grain side is where (x − point)·normal > 0.
    HalfPlane {
        /// A point on the boundary line.
        point: Vector,
        /// Unit normal pointing into the open side.
        normal: Vector,
    },
    /// Thin plate between two points.
    Segment {
        /// First end.
        a: Vector,
        /// Second end.
        b: Vector,
    },
}

/// What a wall is, for reporting and for scenario events (the barge bottom is removed at t = 0).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum WallRole {
    /// The tank floor the load deposits on.
    TankFloor,
    /// Tank side wall.
    TankSide,
    /// Barge side wall.
    BargeSide,
    /// The barge bottom, removed (or slid open) at the release.
    BargeBottom,
    /// Anything else (verification set-ups).
    Other,
}

/// One wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wall {
    /// Geometry.
    pub shape: WallShape,
    /// Which wall of the tank or barge this is (named in errors, moved by the opening).
    pub role: WallRole,
    /// Velocity of the wall (m/s), for a wall that moves (a sliding barge bottom).
    pub velocity: Vector,
}

impl Wall {
    /// Signed distance from `p` to the wall surface and the unit normal from `p` towards the wall.
    #[inline(always)]
    pub fn distance_and_normal(&self, p: Vector) -> (Real, Vector) {
        match self.shape {
            WallShape::HalfPlane { point, normal } => ((p - point).dot(&normal), -normal),
            WallShape::Segment { a, b } => {
                let ab = b - a;
                let len2 = ab.norm_squared();
                let s = if len2 > 0.0 {
                    ((p - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let q = a + ab * s;
                let d = q - p;
                let dist = d.norm();
                if dist > 0.0 {
                    (dist, d / dist)
                } else {
                    (0.0, Vector::new(0.0, -1.0))
                }
            }
        }
    }
}

/// The walls of a simulation.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct WallSet {
    /// Walls in the order they were added; the index is the wall's id within a run.
    pub walls: Vec<Option<Wall>>,
}

impl WallSet {
    /// A tank of `width`: floor z = 0 and sides x = 0 and x = width, as half-planes.
    pub fn tank(width: Real) -> Self {
        let mut w = Self::default();
        let plane = |x: Real, nx: Real, nz: Real| WallShape::HalfPlane {
            point: Vector::new(x, 0.0),
            normal: Vector::new(nx, nz),
        };
        w.add(plane(0.0, 0.0, 1.0), WallRole::TankFloor);
        w.add(plane(0.0, 1.0, 0.0), WallRole::TankSide);
        w.add(plane(width, -1.0, 0.0), WallRole::TankSide);
        w
    }

    /// Adds a wall and returns its index.
    pub fn add(&mut self, shape: WallShape, role: WallRole) -> usize {
        self.walls.push(Some(Wall {
            shape,
            role,
            velocity: Vector::zeros(),
        }));
        self.walls.len() - 1
    }

    /// Removes every wall with `role`; returns how many were removed.
    pub fn remove_role(&mut self, role: WallRole) -> usize {
        let mut n = 0;
        for w in self.walls.iter_mut() {
            if w.is_some_and(|w| w.role == role) {
                *w = None;
                n += 1;
            }
        }
        n
    }

    /// Iterates over present walls with their indices.
    pub fn iter(&self) -> impl Iterator<Item = (usize, &Wall)> {
        self.walls
            .iter()
            .enumerate()
            .filter_map(|(i, w)| w.as_ref().map(|w| (i, w)))
    }

    /// Moves wall `index` to `shape` with `velocity`; returns how far its points moved (m).
    pub fn move_wall(&mut self, index: usize, shape: WallShape, velocity: Vector) -> Real {
        let Some(Some(w)) = self.walls.get_mut(index) else {
            return 0.0;
        };
        let moved = match (w.shape, shape) {
            (WallShape::Segment { a, b }, WallShape::Segment { a: a2, b: b2 }) => {
                (a2 - a).norm().max((b2 - b).norm())
            }
            (WallShape::HalfPlane { point, normal }, WallShape::HalfPlane { point: p2, .. }) => {
                (p2 - point).dot(&normal).abs()
            }
            _ => Real::INFINITY,
        };
        w.shape = shape;
        w.velocity = velocity;
        moved
    }

    /// The wall at `index`, if present.
    pub fn get(&self, index: usize) -> Option<&Wall> {
        self.walls.get(index).and_then(|w| w.as_ref())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector;

    #[test]
    fn segment_distance_uses_nearest_point_including_ends() {
        let w = Wall {
            shape: WallShape::Segment {
                a: vector(0.0, 0.0),
                b: vector(1.0, 0.0),
            },
            role: WallRole::Other,
            velocity: Vector::zeros(),
        };
        let (d, n) = w.distance_and_normal(vector(0.5, 0.2));
        assert!((d - 0.2).abs() < 1e-15 && (n - vector(0.0, -1.0)).norm() < 1e-15);
        let (d, n) = w.distance_and_normal(vector(1.3, 0.4));
        assert!((d - 0.5).abs() < 1e-15);
        assert!((n - vector(-0.6, -0.8)).norm() < 1e-12);
    }
}
