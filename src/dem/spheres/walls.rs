//! Walls of the 3D model (docs/model.md §6): the tank floor, ends and side walls as half-spaces, the
//! barge's walls and bottom as thin rectangular plates.
//!
//! As in 2D a wall is an immovable partner of infinite radius for the contact law (docs/model.md
//! §1.1): a sphere of radius r whose centre is at distance s from the wall overlaps it by δ = r − s,
//! with the normal from the centre towards the nearest wall point. A half-space holds a sphere however
//! deep it presses; a plate is touched from either face or at its rim (the nearest point of the
//! rectangle, its coordinates clamped to the plate's half-widths).

use crate::dem::wall::WallRole;
use crate::math::{Real, Vector3};

/// Shape of a 3D wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum WallShape3 {
    /// Solid half-space: the open side is where (x − point)·normal > 0.
    HalfSpace {
        /// A point on the boundary plane.
        point: Vector3,
        /// Unit normal pointing into the open side.
        normal: Vector3,
    },
    /// Thin rectangle `centre + a u + b v`, |a| ≤ `half_u`, |b| ≤ `half_v` (u, v orthonormal).
    Plate {
        /// Centre of the rectangle.
        centre: Vector3,
        /// First in-plane unit axis.
        u: Vector3,
        /// Second in-plane unit axis, orthogonal to `u`.
        v: Vector3,
        /// Half-width along `u` (m).
        half_u: Real,
        /// Half-width along `v` (m).
        half_v: Real,
    },
}

/// One 3D wall.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Wall3 {
    /// Geometry.
    pub shape: WallShape3,
    /// Which wall of the tank or barge this is.
    pub role: WallRole,
    /// Velocity of the wall (m/s).
    pub velocity: Vector3,
}

impl Wall3 {
    /// A resting half-space through `point` whose open side is towards `normal` (normalised here).
    pub fn half_space(point: Vector3, normal: Vector3, role: WallRole) -> Self {
        Self {
            shape: WallShape3::HalfSpace {
                point,
                normal: normal.normalize(),
            },
            role,
            velocity: Vector3::zeros(),
        }
    }

    /// A resting plate centred at `centre`, spanning `±half_u` along `u` and `±half_v` along `v`
    /// (both normalised here; `v` is made orthogonal to `u`).
    pub fn plate(
        centre: Vector3,
        u: Vector3,
        v: Vector3,
        half_u: Real,
        half_v: Real,
        role: WallRole,
    ) -> Self {
        let u = u.normalize();
        let v = (v - v.dot(&u) * u).normalize();
        Self {
            shape: WallShape3::Plate {
                centre,
                u,
                v,
                half_u,
                half_v,
            },
            role,
            velocity: Vector3::zeros(),
        }
    }

    /// Distance from `p` to the wall surface (signed for a half-space: negative inside the solid)
    /// and the unit normal from `p` towards the wall.
    #[inline]
    pub fn distance_and_normal(&self, p: Vector3) -> (Real, Vector3) {
        match self.shape {
            WallShape3::HalfSpace { point, normal } => ((p - point).dot(&normal), -normal),
            WallShape3::Plate {
                centre,
                u,
                v,
                half_u,
                half_v,
            } => {
                let d = p - centre;
                let a = d.dot(&u).clamp(-half_u, half_u);
                let b = d.dot(&v).clamp(-half_v, half_v);
                let towards = centre + a * u + b * v - p;
                let s = towards.norm();
                if s > 0.0 {
                    (s, towards / s)
                } else {
                    // On the plate itself: any face normal will do; take the one along u × v.
                    (0.0, u.cross(&v))
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector3;

    #[test]
    fn plate_distance_is_to_the_nearest_point_of_the_rectangle() {
        let w = Wall3::plate(
            Vector3::zeros(),
            vector3(1.0, 0.0, 0.0),
            vector3(0.0, 1.0, 0.0),
            1.0,
            2.0,
            WallRole::Other,
        );
        // Above the face: straight down.
        let (s, n) = w.distance_and_normal(vector3(0.5, -1.0, 0.3));
        assert!((s - 0.3).abs() < 1e-15 && (n - vector3(0.0, 0.0, -1.0)).norm() < 1e-15);
        // Beside the rim along x: to the edge point (1, 0, 0).
        let (s, n) = w.distance_and_normal(vector3(4.0, 0.0, 4.0));
        assert!((s - 5.0).abs() < 1e-12, "{s}");
        assert!((n - vector3(-0.6, 0.0, -0.8)).norm() < 1e-12);
    }
}
