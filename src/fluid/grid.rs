//! The staggered MAC grid (Harlow & Welch 1965) and its fields with ghost layers.
//!
//! nx × nz cells of Δx × Δz over 0 ≤ x ≤ nx Δx, 0 ≤ z ≤ nz Δz:
//! * u on vertical faces at (i Δx, (j + ½) Δz), i = 0..=nx, j = 0..nz−1;
//! * w on horizontal faces at ((i + ½) Δx, j Δz), i = 0..nx−1, j = 0..=nz;
//! * pressure and densities at cell centres ((i + ½) Δx, (j + ½) Δz).
//!
//! Every field carries [`GHOST`] ghost layers on each side, filled from the boundary conditions, so
//! that the stencils of advection and diffusion are the same everywhere.

use crate::math::Real;

/// Ghost layers on each side of every field.
pub const GHOST: usize = 2;

/// Where a field's values live.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// Vertical faces (u).
    UFace,
    /// Horizontal faces (w).
    WFace,
    /// Cell centres.
    Cell,
}

/// Grid geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MacGrid {
    /// Cells along x.
    pub nx: usize,
    /// Cells along z.
    pub nz: usize,
    /// Cell width (m).
    pub dx: Real,
    /// Cell height (m).
    pub dz: Real,
}

impl MacGrid {
    /// Number of nodes (ni, nj) of a location.
    pub fn nodes(&self, loc: Location) -> (usize, usize) {
        match loc {
            Location::UFace => (self.nx + 1, self.nz),
            Location::WFace => (self.nx, self.nz + 1),
            Location::Cell => (self.nx, self.nz),
        }
    }

    /// Position of node (0, 0) of a location (m).
    pub fn origin(&self, loc: Location) -> (Real, Real) {
        match loc {
            Location::UFace => (0.0, 0.5 * self.dz),
            Location::WFace => (0.5 * self.dx, 0.0),
            Location::Cell => (0.5 * self.dx, 0.5 * self.dz),
        }
    }

    /// Domain width (m).
    pub fn width(&self) -> Real {
        self.nx as Real * self.dx
    }

    /// Domain height (m).
    pub fn height(&self) -> Real {
        self.nz as Real * self.dz
    }

    /// A zero field at `loc`.
    pub fn field(&self, loc: Location) -> Field {
        let (ni, nj) = self.nodes(loc);
        Field::new(ni, nj)
    }
}

/// Values on ni × nj nodes plus ghost layers.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// Nodes along x.
    pub ni: usize,
    /// Nodes along z.
    pub nj: usize,
    /// Row stride (ni + 2 GHOST).
    pub stride: usize,
    /// Values, row-major in z, including ghosts.
    pub data: Vec<Real>,
}

impl Field {
    /// A zero field.
    pub fn new(ni: usize, nj: usize) -> Self {
        let stride = ni + 2 * GHOST;
        Self {
            ni,
            nj,
            stride,
            data: vec![0.0; stride * (nj + 2 * GHOST)],
        }
    }

    /// Flat index of node (i, j); i, j may reach into the ghosts (−GHOST..).
    #[inline(always)]
    pub fn idx(&self, i: isize, j: isize) -> usize {
        ((j + GHOST as isize) as usize) * self.stride + (i + GHOST as isize) as usize
    }

    /// Value at node (i, j).
    #[inline(always)]
    pub fn at(&self, i: isize, j: isize) -> Real {
        self.data[self.idx(i, j)]
    }

    /// Sets node (i, j).
    #[inline(always)]
    pub fn set(&mut self, i: isize, j: isize, v: Real) {
        let k = self.idx(i, j);
        self.data[k] = v;
    }

    /// Fills every physical node with `f(i, j)`.
    pub fn fill_with(&mut self, mut f: impl FnMut(usize, usize) -> Real) {
        for j in 0..self.nj {
            for i in 0..self.ni {
                self.set(i as isize, j as isize, f(i, j));
            }
        }
    }

    /// Physical values, row-major, without ghosts.
    pub fn interior(&self) -> Vec<Real> {
        let mut v = Vec::with_capacity(self.ni * self.nj);
        for j in 0..self.nj {
            for i in 0..self.ni {
                v.push(self.at(i as isize, j as isize));
            }
        }
        v
    }

    /// Largest |value| over physical nodes.
    pub fn max_abs(&self) -> Real {
        let mut m: Real = 0.0;
        for j in 0..self.nj {
            for i in 0..self.ni {
                m = m.max(self.at(i as isize, j as isize).abs());
            }
        }
        m
    }

    /// First non-finite physical node, if any. Each row is screened first without branches (a
    /// value is infinite or NaN iff all its exponent bits are set; the rows' flags are OR-ed, which
    /// the compiler can do several values at a time); only a row that fails is searched node by
    /// node.
    pub fn first_non_finite(&self) -> Option<(usize, usize)> {
        const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
        for j in 0..self.nj {
            let start = self.idx(0, j as isize);
            let row = &self.data[start..start + self.ni];
            let bad = row.iter().fold(0u64, |acc, x| {
                acc | u64::from(x.to_bits() & EXPONENT == EXPONENT)
            });
            if bad != 0 {
                return row.iter().position(|x| !x.is_finite()).map(|i| (i, j));
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_non_finite_finds_the_first_nan_or_infinity_in_row_order_and_ignores_the_ghosts() {
        let mut f = Field::new(7, 5);
        f.fill_with(|i, j| (i as Real - 3.0) * 1e300 + j as Real);
        // Extreme finite values are finite; a non-finite ghost is not a physical node.
        f.set(0, 0, Real::MAX);
        f.set(1, 0, -Real::MAX);
        f.set(2, 0, Real::MIN_POSITIVE / 4.0);
        f.set(-1, 2, Real::NAN);
        f.set(7, 3, Real::INFINITY);
        assert_eq!(f.first_non_finite(), None);
        for bad in [Real::NAN, Real::INFINITY, Real::NEG_INFINITY, -Real::NAN] {
            let mut g = f.clone();
            g.set(6, 3, bad);
            assert_eq!(g.first_non_finite(), Some((6, 3)), "{bad}");
            g.set(4, 1, bad);
            g.set(5, 1, bad);
            assert_eq!(g.first_non_finite(), Some((4, 1)), "{bad}");
        }
    }
}
