//! What is measured in a dump (docs/model.md §4.1).
//!
//! * Deposit profile: bins of one mean diameter along x; in each bin the thickness is the height of
//!   the highest grain top `z_i + r_i` of the grains whose centres lie in it, and the mass is the sum
//!   of their masses.
//! * Deposit widths: *extent* = `max(x_i + r_i) − min(x_i − r_i)` over deposited grains; *span95* =
//!   the distance between the 2.5 % and 97.5 % quantiles of the deposited mass along x (the central
//!   span holding 95 % of it); *span1d* = from the first to the last bin at least one mean diameter thick.
//! * Deposit surface: the profile drawn as a flume measurement shows it — each bin's top, gaps between
//!   neighbouring grains closed by the running maximum over ±1 bin, then a tent filter over ±2 bins
//!   (a support of five diameters), and 0 where no grain lies within ±1 bin.
//! * Cloud: the front is the 5th percentile of grain height among released grains (the lowest grain
//!   group, robust to a single straggler), its depth `h − z_front`; the spread is the distance between
//!   the 5 % and 95 % quantiles of x.

use crate::math::{Real, Vector, Vector3};
use serde::{Deserialize, Serialize};

/// Deposit profile and widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deposit {
    /// Number of grains counted.
    pub grains: usize,
    /// Bin width (m) = mean diameter.
    pub bin_width: Real,
    /// Left edge of the first bin (m).
    pub x0: Real,
    /// Thickness per bin (m).
    pub thickness: Vec<Real>,
    /// Mass per bin (kg).
    pub mass: Vec<Real>,
    /// Widths (m).
    pub widths: Widths,
    /// Highest point of the deposit (m).
    pub max_thickness: Real,
    /// Mass-weighted centre (m).
    pub center: Real,
    /// Smoothed surface per bin (m), as a profile measured in a flume looks.
    #[serde(default)]
    pub surface: Vec<Real>,
}

/// The smoothed surface of a profile of bin tops (see the module text).
pub fn smoothed_surface(thickness: &[Real]) -> Vec<Real> {
    let n = thickness.len();
    let at = |k: isize| -> Real {
        if k < 0 || k as usize >= n {
            0.0
        } else {
            thickness[k as usize]
        }
    };
    let filled: Vec<Real> = (0..n as isize)
        .map(|k| at(k - 1).max(at(k)).max(at(k + 1)))
        .collect();
    let w = [1.0, 2.0, 3.0, 2.0, 1.0];
    (0..n)
        .map(|k| {
            if filled[k] == 0.0 {
                return 0.0;
            }
            let mut s = 0.0;
            for (o, wo) in w.iter().enumerate() {
                let j = k as isize + o as isize - 2;
                if j >= 0 && (j as usize) < n {
                    s += wo * filled[j as usize];
                }
            }
            s / 9.0
        })
        .collect()
}

/// The three deposit widths (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Widths {
    /// Outermost deposited grains.
    pub extent: Real,
    /// Central span holding 95 % of the mass.
    pub span95: Real,
    /// Where the deposit is at least one diameter thick.
    pub span1d: Real,
}

/// Mass quantile along x: the smallest x at which the cumulative mass reaches `q` of the total.
fn mass_quantile(sorted: &[(Real, Real)], total: Real, q: Real) -> Real {
    let mut acc = 0.0;
    for &(x, m) in sorted {
        acc += m;
        if acc >= q * total {
            return x;
        }
    }
    sorted.last().map_or(0.0, |p| p.0)
}

/// Table 1 of the paper (Shigematsu, Oda & Ujimoto): water depth (m), the paper's computed deposit
/// width (m) and the width measured in the flume (m; none given at 50 cm).
pub const TABLE1: [(Real, Real, Option<Real>); 3] = [
    (0.10, 0.3824, Some(0.40)),
    (0.30, 0.6002, Some(0.50)),
    (0.50, 0.8399, None),
];

/// The row of [`TABLE1`] for a water depth (m), if the paper has one.
pub fn table1_row(depth: Real) -> Option<(Real, Real, Option<Real>)> {
    TABLE1.iter().copied().find(|t| (t.0 - depth).abs() < 1e-9)
}

/// Most bins of a deposit profile. A run's deposit spans at most the tank (a few hundred grain
/// diameters); grains spread wider than this many bins (only damaged input can do that) are binned
/// coarser, and the deposit's `bin_width` says by how much.
pub const MAX_DEPOSIT_BINS: usize = 100_000;

/// Measures the deposit formed by the grains `(position, radius, mass)`; the bin width is `bin`
/// (wider only when the grains span more than [`MAX_DEPOSIT_BINS`] bins).
pub fn deposit(grains: &[(Vector, Real, Real)], bin: Real) -> Deposit {
    if grains.is_empty() || bin <= 0.0 {
        return Deposit {
            grains: 0,
            bin_width: bin,
            x0: 0.0,
            thickness: vec![],
            mass: vec![],
            widths: Widths::default(),
            max_thickness: 0.0,
            center: 0.0,
            surface: vec![],
        };
    }
    let lo = grains
        .iter()
        .map(|g| g.0.x - g.1)
        .fold(Real::INFINITY, Real::min);
    let hi = grains
        .iter()
        .map(|g| g.0.x + g.1)
        .fold(Real::NEG_INFINITY, Real::max);
    let limit = MAX_DEPOSIT_BINS as Real;
    let bin = if (hi - lo).is_finite() && (hi - lo) / bin > limit - 1.0 {
        (hi - lo) / (limit - 1.0)
    } else {
        bin
    };
    let x0 = (lo / bin).floor() * bin;
    // `as usize` maps NaN to 0 and saturates; the cap holds for non-finite spans too.
    let nb = (((hi - x0) / bin).ceil().min(limit) as usize).max(1);
    let mut thickness = vec![0.0; nb];
    let mut mass = vec![0.0; nb];
    for &(p, r, m) in grains {
        let k = (((p.x - x0) / bin) as usize).min(nb - 1);
        thickness[k] = Real::max(thickness[k], p.y + r);
        mass[k] += m;
    }
    let mut sorted: Vec<(Real, Real)> = grains.iter().map(|g| (g.0.x, g.2)).collect();
    sorted.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: Real = sorted.iter().map(|s| s.1).sum();
    let span95 = mass_quantile(&sorted, total, 0.975) - mass_quantile(&sorted, total, 0.025);
    let span1d = span_at_least(&thickness, bin, bin);
    let center = sorted.iter().map(|s| s.0 * s.1).sum::<Real>() / total;
    Deposit {
        grains: grains.len(),
        bin_width: bin,
        x0,
        max_thickness: thickness.iter().copied().fold(0.0, Real::max),
        surface: smoothed_surface(&thickness),
        thickness,
        mass,
        widths: Widths {
            extent: hi - lo,
            span95,
            span1d,
        },
        center,
    }
}

/// From the first to the last bin (of width `bin`) at least `least` thick (m); 0 when none is.
fn span_at_least(thickness: &[Real], bin: Real, least: Real) -> Real {
    let first = thickness.iter().position(|&t| t >= least);
    let last = thickness.iter().rposition(|&t| t >= least);
    match (first, last) {
        (Some(a), Some(b)) => (b + 1 - a) as Real * bin,
        _ => 0.0,
    }
}

/// A 3D deposit (docs/model.md §6): the profile across the barge averaged along y, the thickness
/// map over x–y, and the widths along y.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Deposit3 {
    /// The profile across the barge (the quantity of Table 1): per bin of x the thickness averaged
    /// over y, the mass summed over y; extent and span95 along x as in 2D, span1d on this profile.
    pub profile: Deposit,
    /// The thickness map: the highest sphere top of each cell (m), x fastest, `nx` × `ny` cells of
    /// `profile.bin_width` × `bin_y` from (`profile.x0`, 0).
    pub map: Vec<Real>,
    /// Cells along x.
    pub nx: usize,
    /// Cells along y.
    pub ny: usize,
    /// Cell size along y (m): the tank's length over `ny`.
    pub bin_y: Real,
    /// The widths along y: extent and span95 of the mass along y as along x, span1d on the crest
    /// line (the map's largest thickness of each row of y); `None` where they mean nothing (a barge
    /// spanning a periodic tank).
    pub along_y: Option<Widths>,
}

/// Measures the deposit of spheres `(position, radius, mass)` in a tank of length `length` along y,
/// on bins of `bin` in x and of the nearest divisor of the length in y.
pub fn deposit3(grains: &[(Vector3, Real, Real)], bin: Real, length: Real) -> Deposit3 {
    let flat: Vec<(Vector, Real, Real)> = grains
        .iter()
        .map(|&(p, r, m)| (Vector::new(p.x, p.z), r, m))
        .collect();
    let mut profile = deposit(&flat, bin);
    let bin = profile.bin_width;
    let nx = profile.thickness.len();
    let ny = ((length / bin).round() as usize).clamp(1, MAX_DEPOSIT_BINS);
    let bin_y = length / ny as Real;
    let mut map = vec![0.0; nx * ny];
    if nx > 0 {
        for &(p, r, _) in grains {
            let i = (((p.x - profile.x0) / bin) as usize).min(nx - 1);
            let j = ((p.y / bin_y).floor().max(0.0) as usize).min(ny - 1);
            map[j * nx + i] = Real::max(map[j * nx + i], p.z + r);
        }
    }
    let mean: Vec<Real> = (0..nx)
        .map(|i| (0..ny).map(|j| map[j * nx + i]).sum::<Real>() / ny as Real)
        .collect();
    profile.widths.span1d = span_at_least(&mean, bin, bin);
    profile.max_thickness = mean.iter().copied().fold(0.0, Real::max);
    profile.surface = smoothed_surface(&mean);
    profile.thickness = mean;
    let mut along: Vec<(Real, Real)> = grains.iter().map(|g| (g.0.y, g.2)).collect();
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: Real = along.iter().map(|s| s.1).sum();
    let crest: Vec<Real> = (0..ny)
        .map(|j| {
            map[j * nx..(j + 1) * nx]
                .iter()
                .copied()
                .fold(0.0, Real::max)
        })
        .collect();
    let lo = grains
        .iter()
        .map(|g| g.0.y - g.1)
        .fold(Real::INFINITY, Real::min);
    let hi = grains
        .iter()
        .map(|g| g.0.y + g.1)
        .fold(Real::NEG_INFINITY, Real::max);
    let along_y = if grains.is_empty() {
        Widths::default()
    } else {
        Widths {
            extent: hi - lo,
            span95: mass_quantile(&along, total, 0.975) - mass_quantile(&along, total, 0.025),
            span1d: span_at_least(&crest, bin_y, bin),
        }
    };
    Deposit3 {
        profile,
        map,
        nx,
        ny,
        bin_y,
        along_y: Some(along_y),
    }
}

/// Mean and sample standard deviation of `v` (sd 0 for one value; both NaN for none): the
/// seed-to-seed statistics of a sweep or a calibration.
pub fn mean_sd(v: &[Real]) -> (Real, Real) {
    if v.is_empty() {
        return (Real::NAN, Real::NAN);
    }
    let n = v.len() as Real;
    let m = v.iter().sum::<Real>() / n;
    let sd = if v.len() > 1 {
        (v.iter().map(|x| (x - m).powi(2)).sum::<Real>() / (n - 1.0)).sqrt()
    } else {
        0.0
    };
    (m, sd)
}

/// Plain quantile of a sorted slice (nearest rank).
fn quantile(sorted: &[Real], q: Real) -> Real {
    if sorted.is_empty() {
        return 0.0;
    }
    let k = ((q * (sorted.len() - 1) as Real).round() as usize).min(sorted.len() - 1);
    sorted[k]
}

/// One sample of the cloud's time series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CloudSample {
    /// Time after release (s).
    pub time: Real,
    /// Grains released (below the barge bottom).
    pub released: usize,
    /// Front depth below the water surface (m); 0 before any grain is in the water.
    pub front_depth: Real,
    /// Horizontal spread, 5–95 % of x (m).
    pub spread: Real,
    /// Grain kinetic energy (J).
    pub kinetic_energy: Real,
    /// Grains slower than the scenario's rest speed (`run.rest_speed`) at this instant.
    #[serde(default)]
    pub resting: usize,
}

/// The time from which at least `fraction` of the `grains` rest in every later sample of `series`
/// (the first sample of the last unbroken run of such samples); `None` if the last sample has fewer.
/// A dump whose last grains are carried by the flow long after the deposit has formed rests late by
/// the run's rule (every grain), while this time says when the deposit stopped changing.
pub fn resting_from(series: &[CloudSample], grains: usize, fraction: Real) -> Option<Real> {
    let need = share_of(fraction, grains);
    let mut from = None;
    for s in series.iter().rev() {
        if s.resting < need {
            break;
        }
        from = Some(s.time);
    }
    from
}

/// How many of `grains` make up the share `fraction` (0 < f ≤ 1): ⌈f · grains⌉, at least one of a
/// non-empty load. A product that lands a rounding error above a whole number counts as that number
/// (0.07 · 100 is 7.000000000000001 in floating point: 7 grains, not 8).
pub fn share_of(fraction: Real, grains: usize) -> usize {
    let k = (fraction * grains as Real - 1e-9).ceil();
    (k.max(1.0) as usize).min(grains)
}

/// Front height (5th percentile of z) and spread (5–95 % of x) of the given positions.
pub fn cloud_front_and_spread(positions: &[Vector]) -> (Real, Real) {
    let mut z: Vec<Real> = positions.iter().map(|p| p.y).collect();
    let mut x: Vec<Real> = positions.iter().map(|p| p.x).collect();
    z.sort_by(|a, b| a.total_cmp(b));
    x.sort_by(|a, b| a.total_cmp(b));
    (quantile(&z, 0.05), quantile(&x, 0.95) - quantile(&x, 0.05))
}

/// Front speed (m/s) from a time series: least-squares slope of front depth over the samples whose
/// front is between `from` and `to` of the water depth.
pub fn front_speed(series: &[CloudSample], depth: Real, from: Real, to: Real) -> Option<Real> {
    let pts: Vec<(Real, Real)> = series
        .iter()
        .filter(|s| s.front_depth >= from * depth && s.front_depth <= to * depth)
        .map(|s| (s.time, s.front_depth))
        .collect();
    slope(&pts)
}

/// The cloud's growth rate α = d(b)/d(z_f): the least-squares slope of its half-width b (half the
/// 5–95 % spread in x) against its front depth z_f over the samples whose front is between `from`
/// and `to` of the depth. A thermal (a buoyant cloud far from its source) grows linearly with
/// α ≈ 0.2–0.3 for a round cloud (Scorer 1957; Rahimipour & Wilkinson 1992 for particle clouds).
pub fn growth_rate(series: &[CloudSample], depth: Real, from: Real, to: Real) -> Option<Real> {
    let pts: Vec<(Real, Real)> = series
        .iter()
        .filter(|s| s.front_depth >= from * depth && s.front_depth <= to * depth)
        .map(|s| (s.front_depth, 0.5 * s.spread))
        .collect();
    slope(&pts)
}

/// Least-squares slope of y against x; `None` with fewer than three points or no spread in x.
pub fn slope(pts: &[(Real, Real)]) -> Option<Real> {
    if pts.len() < 3 {
        return None;
    }
    let n = pts.len() as Real;
    let mt = pts.iter().map(|p| p.0).sum::<Real>() / n;
    let md = pts.iter().map(|p| p.1).sum::<Real>() / n;
    let num: Real = pts.iter().map(|p| (p.0 - mt) * (p.1 - md)).sum();
    let den: Real = pts.iter().map(|p| (p.0 - mt).powi(2)).sum();
    (den > 0.0).then(|| num / den)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::vector;
    use crate::math::Vector3;

    #[test]
    fn widths_of_a_single_layer_of_touching_grains() {
        // 11 grains of d = 1 in a row on the floor from x = 0.5 to 10.5: extent 11.
        let g: Vec<_> = (0..11)
            .map(|k| (vector(0.5 + k as Real, 0.5), 0.5, 1.0))
            .collect();
        let d = deposit(&g, 1.0);
        assert!((d.widths.extent - 11.0).abs() < 1e-12);
        assert!((d.widths.span1d - 11.0).abs() < 1e-12);
        // 95 % of 11 equal masses: from the 1st (2.5 % → grain 0) to the 11th (97.5 % → grain 10).
        assert!((d.widths.span95 - 10.0).abs() < 1e-12);
        assert!((d.center - 5.5).abs() < 1e-12);
    }

    #[test]
    fn a_cone_growing_at_alpha_has_that_growth_rate() {
        // Spread 2 (b0 + α z_f) with α = 0.25, sampled as the front sinks 1 m at 0.5 m/s.
        let series: Vec<CloudSample> = (0..=20)
            .map(|k| {
                let z = 0.05 * k as Real;
                CloudSample {
                    time: 2.0 * z,
                    released: 10,
                    front_depth: z,
                    spread: 2.0 * (0.02 + 0.25 * z),
                    kinetic_energy: 0.0,
                    resting: 0,
                }
            })
            .collect();
        let a = growth_rate(&series, 1.0, 0.2, 0.8).unwrap();
        assert!((a - 0.25).abs() < 1e-12, "{a}");
        assert!((front_speed(&series, 1.0, 0.2, 0.8).unwrap() - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_3d_deposit_averages_its_profile_along_y() {
        // A layer of d = 1 spheres on the floor, 11 across (x 0.5 … 10.5) in 4 rows along a tank
        // 4 long, and a second layer over x 3.5 … 6.5 in rows y = 0.5, 1.5 only (half the length):
        // the thickness map is 1 or 2; averaged along y, 1.5 over the second layer, 1 elsewhere.
        let mut g = Vec::new();
        for j in 0..4 {
            for k in 0..11 {
                g.push((
                    Vector3::new(0.5 + k as Real, 0.5 + j as Real, 0.5),
                    0.5,
                    1.0,
                ));
            }
        }
        for j in 0..2 {
            for k in 3..7 {
                g.push((
                    Vector3::new(0.5 + k as Real, 0.5 + j as Real, 1.5),
                    0.5,
                    1.0,
                ));
            }
        }
        let d = deposit3(&g, 1.0, 4.0);
        assert_eq!((d.nx, d.ny), (11, 4));
        assert_eq!(d.bin_y, 1.0);
        let want: Vec<Real> = (0..11)
            .map(|k| if (3..7).contains(&k) { 1.5 } else { 1.0 })
            .collect();
        assert_eq!(d.profile.thickness, want);
        assert_eq!(d.map[3], 2.0);
        assert_eq!(d.map[2 * 11 + 3], 1.0);
        assert_eq!(d.profile.max_thickness, 1.5);
        // Across: the widths of the 2D measure on the same centres.
        assert!((d.profile.widths.extent - 11.0).abs() < 1e-12);
        assert!((d.profile.widths.span1d - 11.0).abs() < 1e-12);
        assert_eq!(d.profile.mass.iter().sum::<Real>(), 52.0);
        // Along y: the spheres span 0 … 4.
        let along = d.along_y.unwrap();
        assert!((along.extent - 4.0).abs() < 1e-12);
        assert!((along.span1d - 4.0).abs() < 1e-12);
    }

    #[test]
    fn grains_spread_beyond_the_bin_cap_are_binned_coarser_and_the_mass_is_kept() {
        // A damaged state: one grain 1e300 m away. The profile stays within the cap, says its
        // coarser bin, keeps every grain's mass, and the mass quantiles still see both grains.
        let g = [(vector(0.0, 0.5), 0.5, 1.0), (vector(1e300, 0.5), 0.5, 3.0)];
        let d = deposit(&g, 1.0);
        assert!(d.mass.len() <= MAX_DEPOSIT_BINS);
        assert!(d.bin_width > 1e294, "bin {}", d.bin_width);
        assert_eq!(d.mass.iter().sum::<Real>(), 4.0);
        assert!((d.widths.span95 - 1e300).abs() < 1e286);
        // A sane deposit keeps the bin it was given.
        assert_eq!(deposit(&g[..1], 1.0).bin_width, 1.0);
    }

    #[test]
    fn resting_from_is_the_start_of_the_last_unbroken_run_of_samples_with_enough_grains_at_rest() {
        let series = |resting: &[usize]| -> Vec<CloudSample> {
            resting
                .iter()
                .enumerate()
                .map(|(k, &r)| CloudSample {
                    time: 0.5 * k as Real,
                    released: 200,
                    front_depth: 0.0,
                    spread: 0.0,
                    kinetic_energy: 0.0,
                    resting: r,
                })
                .collect()
        };
        // 99 % of 200 grains is 198: reached at 1.0 s, lost at 1.5 s (a grain picked up again),
        // reached again from 2.0 s on.
        let s = series(&[0, 150, 198, 197, 199, 200, 198]);
        assert_eq!(resting_from(&s, 200, 0.99), Some(2.0));
        // 99 % of 150 grains is 148.5, so 149 are needed; the last sample has 148.
        assert_eq!(resting_from(&series(&[150, 149, 148]), 150, 0.99), None);
        assert_eq!(
            resting_from(&series(&[148, 149, 149]), 150, 0.99),
            Some(0.5)
        );
        assert_eq!(resting_from(&[], 150, 0.99), None);
    }
}
