//! Figures a user reads: deposit profiles for several depths (the counterpart of the paper's Fig. 5),
//! snapshots of grains over the flow speed with arrows and a colour key (Figs. 2 and 4), and the
//! cloud's descent, front depth and spread against time beside the single grain's settling line
//! w_t t (Fig. 3), each written as SVG and PNG.
//!
//! Text is laid out with DejaVu Sans, loaded from the system (Debian's `fonts-dejavu-core`); without
//! it no figure can be drawn and the functions say so (a run goes on without its figures).

use crate::analysis::{CloudSample, Deposit};
use crate::math::Real;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Errors writing a figure.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// No font to lay out text.
    #[error("no font for figures: install Debian's fonts-dejavu-core (looked for {0})")]
    NoFont(String),
    /// Drawing or writing failed.
    #[error("cannot write figure {path}: {message}")]
    Draw {
        /// The recording file.
        path: String,
        /// Cause.
        message: String,
    },
}

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers a font for bitmap output once; false when none is available.
fn bitmap_font() -> bool {
    static OK: OnceLock<bool> = OnceLock::new();
    *OK.get_or_init(|| {
        for p in FONT_PATHS {
            if let Ok(bytes) = std::fs::read(p) {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return true;
                }
            }
        }
        false
    })
}

fn err(path: &Path, e: impl std::fmt::Display) -> ReportError {
    ReportError::Draw {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Draws a figure twice, as `stem.svg` and `stem.png` of `size` pixels: `$draw` is called with the
/// drawing area of each backend and returns `Result<(), String>`. Evaluates to the files written.
macro_rules! svg_and_png {
    ($stem:expr, $size:expr, $draw:expr) => {{
        if !bitmap_font() {
            return Err(ReportError::NoFont(FONT_PATHS.join(", ")));
        }
        let svg = $stem.with_extension("svg");
        $draw(SVGBackend::new(&svg, $size).into_drawing_area()).map_err(|e| err(&svg, e))?;
        let png = $stem.with_extension("png");
        $draw(BitMapBackend::new(&png, $size).into_drawing_area()).map_err(|e| err(&png, e))?;
        Ok(vec![svg, png])
    }};
}

/// One curve of the profile figure.
pub struct ProfileCurve<'a> {
    /// Legend.
    pub label: String,
    /// The deposit.
    pub deposit: &'a Deposit,
}

fn draw_profiles<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    curves: &[ProfileCurve],
    center: Real,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut xmax: Real = 0.05;
    let mut ymax: Real = 0.005;
    for c in curves {
        let d = c.deposit;
        for (k, &t) in d.thickness.iter().enumerate() {
            if t > 0.0 {
                xmax = xmax.max((d.x0 + (k as Real + 0.5) * d.bin_width - center).abs());
                ymax = ymax.max(t);
            }
        }
    }
    let (xm, ym) = (xmax * 100.0 * 1.05, ymax * 100.0 * 1.15);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Deposit profile (thickness against distance from the release centre)",
            ("sans-serif", 20),
        )
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(-xm..xm, 0.0..ym)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("x - x_c (cm)")
        .y_desc("thickness (cm)")
        .draw()
        .map_err(|e| e.to_string())?;
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (n, c) in curves.iter().enumerate() {
        let d = c.deposit;
        let color = colors[n % colors.len()];
        chart
            .draw_series(LineSeries::new(
                surface_points(d, center),
                color.stroke_width(2),
            ))
            .map_err(|e| e.to_string())?
            .label(c.label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png` with the deposit profiles; returns the files written.
pub fn deposit_profiles(
    curves: &[ProfileCurve],
    center: Real,
    stem: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    svg_and_png!(stem, (900, 500), |root| draw_profiles(root, curves, center))
}

/// One panel of the sweep figure: the deposits of one depth (one per seed) and the widths to mark.
pub struct ProfilePanel<'a> {
    /// Panel title.
    pub label: String,
    /// One deposit per seed.
    pub deposits: Vec<&'a Deposit>,
    /// Widths to mark as ±w/2 about the centre: (label, width in m).
    pub marks: Vec<(String, Real)>,
}

fn surface_points(d: &Deposit, center: Real) -> Vec<(f64, f64)> {
    d.surface
        .iter()
        .enumerate()
        .map(|(k, &t)| {
            (
                (d.x0 + (k as Real + 0.5) * d.bin_width - center) * 100.0,
                t * 100.0,
            )
        })
        .collect()
}

fn draw_panels<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    panels: &[ProfilePanel],
    center: Real,
    title: &str,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let root = root
        .titled(
            &format!("Deposit profiles ({title}), one curve per seed; marks: Table 1 widths"),
            ("sans-serif", 20),
        )
        .map_err(|e| e.to_string())?;
    let mut xmax: Real = 0.05;
    let mut ymax: Real = 0.005;
    for p in panels {
        for d in &p.deposits {
            for (x, t) in surface_points(d, center) {
                if t > 0.0 {
                    xmax = xmax.max(x.abs() / 100.0);
                    ymax = ymax.max(t / 100.0);
                }
            }
        }
        for (_, w) in &p.marks {
            xmax = xmax.max(0.5 * w);
        }
    }
    let (xm, ym) = (xmax * 100.0 * 1.05, ymax * 100.0 * 1.2);
    let areas = root.split_evenly((panels.len().max(1), 1));
    let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
    for (p, area) in panels.iter().zip(areas) {
        let mut chart = ChartBuilder::on(&area)
            .caption(&p.label, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(-xm..xm, 0.0..ym)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc("x - x_c (cm)")
            .y_desc("thickness (cm)")
            .draw()
            .map_err(|e| e.to_string())?;
        for (n, d) in p.deposits.iter().enumerate() {
            let color = colors[n % colors.len()];
            chart
                .draw_series(LineSeries::new(
                    surface_points(d, center),
                    color.mix(0.8).stroke_width(2),
                ))
                .map_err(|e| e.to_string())?
                .label(format!("seed {}", n + 1))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        for (k, (label, w)) in p.marks.iter().enumerate() {
            let style = if k == 0 {
                BLACK
            } else {
                RGBColor(120, 120, 120)
            };
            let half = 0.5 * w * 100.0;
            for x in [-half, half] {
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(x, 0.0), (x, ym)],
                        6,
                        4,
                        style.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{label} {:.0} cm", w * 100.0),
                    (-half + 0.01 * xm, ym * (0.92 - 0.1 * k as f64)),
                    ("sans-serif", 13),
                )))
                .map_err(|e| e.to_string())?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png`: one panel per depth on one x scale (the counterpart of the
/// paper's Fig. 5); returns the files written.
pub fn deposit_panels(
    panels: &[ProfilePanel],
    center: Real,
    title: &str,
    stem: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    let size = (1000, 260 * panels.len().max(1) as u32 + 40);
    svg_and_png!(stem, size, |root| draw_panels(root, panels, center, title))
}

/// The flow speed on the cells of a snapshot's window, drawn as a colour map under the grains.
pub struct SpeedField<'a> {
    /// Left and bottom edges of the first cell (m).
    pub origin: (Real, Real),
    /// Cell sizes along x and z (m).
    pub cell: (Real, Real),
    /// Cells along x (the row length of `speed`).
    pub nx: usize,
    /// |u| at the cell centres (m/s), row-major from the bottom row.
    pub speed: &'a [Real],
}

/// Width of a snapshot's colour and arrow key (pixels).
const KEY_WIDTH: u32 = 130;

/// What a snapshot shows.
pub struct Snapshot<'a> {
    /// Simulated time (s).
    pub time: Real,
    /// Grain centres (x, z) and radii (m).
    pub grains: &'a [(Real, Real, Real)],
    /// Flow arrows: (x, z, u, w) at sample points (m, m/s).
    pub arrows: &'a [(Real, Real, Real, Real)],
    /// The flow speed under the grains, with a colour key; `None` for a figure without flow.
    pub speed: Option<SpeedField<'a>>,
    /// Window shown: x from, x to, z from, z to (m).
    pub window: (Real, Real, Real, Real),
    /// Water depth (m).
    pub depth: Real,
}

/// The smallest of 1, 1.5, 2, 2.5, 3, 4, 5, 6, 8 × 10^k at or above `v` (> 0): a colour key's or
/// an arrow key's range.
pub fn nice_ceiling(v: Real) -> Real {
    let e = 10f64.powf(v.log10().floor());
    [1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0]
        .into_iter()
        .map(|m| m * e)
        .find(|&c| c >= v * (1.0 - 1e-12))
        .unwrap_or(10.0 * e)
}

/// A light sequential colour map for speed (0 → pale yellow, 1 → deep blue; ColorBrewer's YlGnBu
/// anchors), so that brown grains and black arrows stay readable on it.
pub fn speed_colour(f: Real) -> RGBColor {
    const STOPS: [(u8, u8, u8); 6] = [
        (255, 255, 217),
        (199, 233, 180),
        (127, 205, 187),
        (65, 182, 196),
        (34, 94, 168),
        (12, 44, 132),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = f * (STOPS.len() - 1) as Real;
    let k = (x.floor() as usize).min(STOPS.len() - 2);
    let t = x - k as Real;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |p: u8, q: u8| (p as Real + t * (q as Real - p as Real)).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// A key's number: no decimals when whole, else as few as show it (to 0.01).
fn round_label(v: Real) -> String {
    if (v - v.round()).abs() < 1e-9 {
        format!("{v:.0}")
    } else if (10.0 * v - (10.0 * v).round()).abs() < 1e-9 {
        format!("{v:.1}")
    } else {
        format!("{v:.2}")
    }
}

/// An arrow from `(x, z)` along `(dx, dz)` (chart units) with a head a quarter of its length.
fn arrow(x: f64, z: f64, dx: f64, dz: f64) -> [Vec<(f64, f64)>; 2] {
    let (hx, hz) = (0.28 * dx, 0.28 * dz);
    let tip = (x + dx, z + dz);
    // The head's two barbs at ±25° from the shaft, drawn back from the tip.
    let (c, s) = (0.906, 0.423);
    let b1 = (tip.0 - (c * hx - s * hz), tip.1 - (s * hx + c * hz));
    let b2 = (tip.0 - (c * hx + s * hz), tip.1 - (-s * hx + c * hz));
    [vec![(x, z), tip], vec![b1, tip, b2]]
}

fn draw_snapshot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: &Snapshot,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (x0, x1, z0, z1) = s.window;
    let cm = |v: Real| v * 100.0;
    let vmax_data = s
        .arrows
        .iter()
        .map(|a| (a.2 * a.2 + a.3 * a.3).sqrt())
        .chain(s.speed.iter().flat_map(|f| f.speed.iter().copied()))
        .filter(|v| v.is_finite())
        .fold(0.0, Real::max);
    // The colour key's range (m/s), a round number at or above the largest speed shown.
    let vkey = nice_ceiling(vmax_data.max(1e-4));
    let key_w = if s.speed.is_some() { KEY_WIDTH } else { 0 };
    let (plot, key) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(key_w));
    let title = if s.speed.is_some() {
        format!(
            "t = {:.2} s after release: grains, flow arrows and flow speed",
            s.time
        )
    } else {
        format!("t = {:.2} s after release", s.time)
    };
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(cm(x0)..cm(x1), cm(z0)..cm(z1))
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (cm)")
        .y_desc("z (cm)")
        .draw()
        .map_err(|e| e.to_string())?;
    if let Some(f) = &s.speed {
        chart
            .draw_series(f.speed.iter().enumerate().filter_map(|(k, &v)| {
                let (i, j) = ((k % f.nx) as Real, (k / f.nx) as Real);
                let (xa, za) = (f.origin.0 + i * f.cell.0, f.origin.1 + j * f.cell.1);
                let (xb, zb) = (xa + f.cell.0, za + f.cell.1);
                if xb < x0 || xa > x1 {
                    return None;
                }
                Some(Rectangle::new(
                    [(cm(xa.max(x0)), cm(za)), (cm(xb.min(x1)), cm(zb))],
                    speed_colour(v / vkey).filled(),
                ))
            }))
            .map_err(|e| e.to_string())?;
    }
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(cm(x0), cm(s.depth)), (cm(x1), cm(s.depth))],
            BLUE.stroke_width(2),
        )))
        .map_err(|e| e.to_string())?;
    let px_per_cm = plot.dim_in_pixel().0 as Real / cm(x1 - x0);
    chart
        .draw_series(s.grains.iter().map(|&(x, z, r)| {
            Circle::new(
                (cm(x), cm(z)),
                ((cm(r) * px_per_cm).max(1.5)) as i32,
                RGBColor(150, 95, 35).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    // Arrows: the arrow key's speed is drawn as long as the arrows' spacing.
    let spacing = if s.arrows.len() > 1 {
        ((s.arrows[1].0 - s.arrows[0].0).abs()).max(1e-3)
    } else {
        0.01
    };
    // The arrow key: a round number at or above the 90th percentile of the arrows' speeds, so that
    // the circulation is seen where it is moderate; the few faster arrows (shown white on the
    // darkest colours) are cut at 1.5 spacings, so that they stay in their place.
    let mut speeds: Vec<Real> = s
        .arrows
        .iter()
        .map(|a| (a.2 * a.2 + a.3 * a.3).sqrt())
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    speeds.sort_by(|a, b| a.total_cmp(b));
    let p90 = speeds
        .get((0.9 * speeds.len() as Real) as usize)
        .or(speeds.last())
        .copied()
        .unwrap_or(0.0);
    let akey = nice_ceiling(p90.max(1e-4));
    let scale = spacing / akey;
    // Arrows slower than a twentieth of the key are left out: in still water they would be dots.
    let shown = s.arrows.iter().filter(|a| {
        let v = (a.2 * a.2 + a.3 * a.3).sqrt();
        v.is_finite() && v > 0.05 * akey
    });
    for &(x, z, u, w) in shown {
        let v = (u * u + w * w).sqrt();
        let colour = if s.speed.is_some() && v / vkey > 0.6 {
            WHITE
        } else {
            BLACK
        };
        let cut = (1.5 * akey / v).min(1.0);
        for line in arrow(cm(x), cm(z), cm(u * scale * cut), cm(w * scale * cut)) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    line,
                    colour.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?;
        }
    }
    if s.speed.is_some() {
        draw_speed_key(&key, vkey, akey, cm(spacing))?;
    }
    root.present().map_err(|e| e.to_string())
}

/// A colour bar of [`speed_colour`] in `key` under `title`, from pixel row 45 down to `bottom`,
/// with five ticks labelled from 0 to `top_value` (in the title's unit).
fn colour_bar<DB: DrawingBackend>(
    key: &DrawingArea<DB, Shift>,
    title: &str,
    bottom: i32,
    top_value: Real,
) -> Result<(), String> {
    let top = 45;
    let (bx0, bx1) = (10, 30);
    let text = ("sans-serif", 13).into_font();
    key.draw(&Text::new(title, (4, 22), text.clone()))
        .map_err(|e| e.to_string())?;
    let n = (bottom - top).max(1);
    for p in 0..n {
        let f = 1.0 - p as Real / n as Real;
        key.draw(&Rectangle::new(
            [(bx0, top + p), (bx1, top + p + 1)],
            speed_colour(f).filled(),
        ))
        .map_err(|e| e.to_string())?;
    }
    key.draw(&Rectangle::new([(bx0, top), (bx1, bottom)], BLACK))
        .map_err(|e| e.to_string())?;
    for k in 0..=4 {
        let f = k as Real / 4.0;
        let y = bottom - (f * (bottom - top) as Real).round() as i32;
        key.draw(&PathElement::new(vec![(bx1, y), (bx1 + 5, y)], BLACK))
            .map_err(|e| e.to_string())?;
        key.draw(&Text::new(
            round_label(f * top_value),
            (bx1 + 8, y - 6),
            text.clone(),
        ))
        .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The colour bar of a snapshot (0 to `vkey` m/s, in cm/s) and the arrow key below it (an arrow
/// `spacing_cm` long on the x axis is `akey` m/s).
fn draw_speed_key<DB: DrawingBackend>(
    key: &DrawingArea<DB, Shift>,
    vkey: Real,
    akey: Real,
    spacing_cm: Real,
) -> Result<(), String> {
    let h = key.dim_in_pixel().1 as i32;
    let text = ("sans-serif", 13).into_font();
    colour_bar(key, "speed (cm/s)", h - 70, vkey * 100.0)?;
    // The arrow key: what an arrow's length means (an arrow as long as the arrows' spacing on the
    // x axis moves at the top of the colour bar).
    key.draw(&Text::new(
        format!("arrow {} cm long", round_label(spacing_cm)),
        (4, h - 50),
        text.clone(),
    ))
    .map_err(|e| e.to_string())?;
    key.draw(&Text::new(
        format!("= {} cm/s", round_label(akey * 100.0)),
        (4, h - 34),
        text,
    ))
    .map_err(|e| e.to_string())?;
    Ok(())
}

/// Writes `stem.svg` and `stem.png` with a snapshot; returns the files written.
pub fn snapshot(s: &Snapshot, stem: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let plot_w = 1000u32;
    let key_w = if s.speed.is_some() { KEY_WIDTH } else { 0 };
    let h = ((plot_w as Real * (s.window.3 - s.window.2) / (s.window.1 - s.window.0)) as u32)
        .clamp(200, 900);
    svg_and_png!(stem, (plot_w + key_w, h), |root| draw_snapshot(root, s))
}

/// What the descent figure shows (the counterpart of the paper's Fig. 3).
pub struct Descent<'a> {
    /// The cloud's time series.
    pub series: &'a [CloudSample],
    /// Water depth (m).
    pub depth: Real,
    /// The single grain's settling speed under the scenario's drag law (m/s).
    pub terminal_speed: Real,
    /// A line for the title (scenario, depth, coupling).
    pub label: String,
}

fn draw_descent<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    d: &Descent,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (title, body) = root.split_vertically(34);
    title
        .draw(&Text::new(
            format!("Descent of the cloud: {}", d.label),
            (12, 8),
            ("sans-serif", 20).into_font(),
        ))
        .map_err(|e| e.to_string())?;
    let (top, bottom) = body.split_vertically(body.dim_in_pixel().1 / 2);
    let in_water: Vec<&CloudSample> = d.series.iter().filter(|c| c.released > 0).collect();
    let t_end = d.series.last().map_or(1.0, |c| c.time).max(0.1);
    let h_cm = d.depth * 100.0;

    let mut chart = ChartBuilder::on(&top)
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, (h_cm * 1.08)..0.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time after release (s)")
        .y_desc("front depth (cm)")
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(LineSeries::new(
            in_water.iter().map(|c| (c.time, c.front_depth * 100.0)),
            BLUE.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label("cloud front (5th percentile of grain height)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    let t_floor = (d.depth / d.terminal_speed.max(1e-9)).min(t_end);
    let w_t = d.terminal_speed;
    chart
        .draw_series(DashedLineSeries::new(
            (0..=50).map(|k| {
                let t = t_floor * k as f64 / 50.0;
                (t, w_t * t * 100.0)
            }),
            6,
            4,
            BLACK.stroke_width(1),
        ))
        .map_err(|e| e.to_string())?
        .label(format!("one grain alone: w_t = {:.1} cm/s", w_t * 100.0))
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(0.0, h_cm), (t_end, h_cm)],
            RGBColor(150, 95, 35).stroke_width(2),
        )))
        .map_err(|e| e.to_string())?
        .label("floor")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 20, y)],
                RGBColor(150, 95, 35).stroke_width(2),
            )
        });
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;

    let smax = in_water
        .iter()
        .map(|c| c.spread * 100.0)
        .fold(1.0, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&bottom)
        .margin(12)
        .x_label_area_size(35)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, 0.0..smax)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("time after release (s)")
        .y_desc("spread (cm)")
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(LineSeries::new(
            in_water.iter().map(|c| (c.time, c.spread * 100.0)),
            RED.stroke_width(2),
        ))
        .map_err(|e| e.to_string())?
        .label("horizontal spread of the grains (5-95 % of x)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png` with the cloud's front depth and spread against time beside the
/// single grain's settling line; returns the files written.
pub fn descent(d: &Descent, stem: &Path) -> Result<Vec<PathBuf>, ReportError> {
    svg_and_png!(stem, (1000, 700), |root| draw_descent(root, d))
}

/// Writes `stem.svg` and `stem.png`: the plan view of a 3D deposit, each cell of its thickness map
/// coloured by its thickness (0 white, the largest thickness deep blue), x from the release centre
/// `center` across, y along; returns the files written.
pub fn deposit_map(
    d: &crate::analysis::Deposit3,
    center: Real,
    title: &str,
    stem: &Path,
) -> Result<Vec<PathBuf>, ReportError> {
    let (xr, yr) = map_window(d, center);
    // True aspect where it fits: the plot's height follows the window's, within 250–900 pixels.
    let h = ((900.0 * (yr.1 - yr.0) / (xr.1 - xr.0)) as u32).clamp(250, 900) + 90;
    svg_and_png!(stem, (1000 + KEY_WIDTH, h), |root| draw_map(
        root, d, center, title
    ))
}

/// The window of a plan view (cm): x from the release centre, ±5 cm at least; y over the cells the
/// deposit covers with a centimetre either side, within the tank.
fn map_window(d: &crate::analysis::Deposit3, center: Real) -> ((Real, Real), (Real, Real)) {
    let p = &d.profile;
    let mut xmax: Real = 0.05;
    for (k, &t) in p.thickness.iter().enumerate() {
        if t > 0.0 {
            xmax = xmax.max((p.x0 + (k as Real + 0.5) * p.bin_width - center).abs());
        }
    }
    let xm = xmax * 100.0 * 1.05;
    let length = d.bin_y * d.ny as Real;
    let rows: Vec<usize> = (0..d.ny)
        .filter(|&j| d.map[j * d.nx..(j + 1) * d.nx].iter().any(|&t| t > 0.0))
        .collect();
    let (lo, hi) = match (rows.first(), rows.last()) {
        (Some(&a), Some(&b)) => (
            (a as Real * d.bin_y - 0.01).max(0.0),
            ((b + 1) as Real * d.bin_y + 0.01).min(length),
        ),
        _ => (0.0, length),
    };
    ((-xm, xm), (lo * 100.0, hi * 100.0))
}

fn draw_map<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    d: &crate::analysis::Deposit3,
    center: Real,
    title: &str,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (plot, key) = root.split_horizontally(root.dim_in_pixel().0.saturating_sub(KEY_WIDTH));
    let p = &d.profile;
    let cm = |v: Real| v * 100.0;
    let ((xa, xb), (ya, yb)) = map_window(d, center);
    let tmax = d.map.iter().copied().fold(0.0, Real::max);
    let tkey = nice_ceiling(tmax.max(1e-4));
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, ("sans-serif", 18))
        .margin(15)
        .x_label_area_size(40)
        .y_label_area_size(55)
        .build_cartesian_2d(xa..xb, ya..yb)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x - x_c (cm), across the barge")
        .y_desc("y (cm), along the barge")
        .draw()
        .map_err(|e| e.to_string())?;
    let cells = (0..d.ny).flat_map(|j| (0..d.nx).map(move |i| (i, j)));
    chart
        .draw_series(cells.filter_map(|(i, j)| {
            let t = d.map[j * d.nx + i];
            (t > 0.0).then(|| {
                let x = cm(p.x0 + i as Real * p.bin_width - center);
                let y = cm(j as Real * d.bin_y);
                Rectangle::new(
                    [(x, y), (x + cm(p.bin_width), y + cm(d.bin_y))],
                    speed_colour(t / tkey).filled(),
                )
            })
        }))
        .map_err(|e| e.to_string())?;
    let h = key.dim_in_pixel().1 as i32;
    colour_bar(&key, "thickness (mm)", h - 50, tkey * 1e3)?;
    root.present().map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_ranges_are_the_round_number_at_or_above_the_largest_value() {
        for (v, want) in [
            (0.0224, 0.025),
            (0.025, 0.025),
            (0.026, 0.03),
            (0.11, 0.15),
            (3.5, 4.0),
            (7.0, 8.0),
            (8.5, 10.0),
        ] {
            let got = nice_ceiling(v);
            assert!((got - want).abs() < 1e-12 * want, "{v}: {got} != {want}");
        }
    }

    #[test]
    fn speed_colours_run_from_pale_to_deep_and_clamp_outside() {
        assert_eq!(speed_colour(0.0), RGBColor(255, 255, 217));
        assert_eq!(speed_colour(1.0), RGBColor(12, 44, 132));
        assert_eq!(speed_colour(-1.0), speed_colour(0.0));
        assert_eq!(speed_colour(2.0), speed_colour(1.0));
        assert_eq!(speed_colour(Real::NAN), speed_colour(0.0));
        // Darker (smaller sum of channels) as the speed grows.
        let lum = |c: RGBColor| c.0 as u32 + c.1 as u32 + c.2 as u32;
        assert!((1..=10).all(
            |k| lum(speed_colour(k as Real / 10.0)) < lum(speed_colour((k - 1) as Real / 10.0))
        ));
    }
}
