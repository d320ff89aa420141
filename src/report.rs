//! Figures a user reads: deposit profiles for several depths (the counterpart of the paper's Fig. 5)
//! and snapshots of grains with flow arrows (Figs. 2–4), each written as SVG and PNG.
//!
//! Text is laid out with DejaVu Sans, loaded from the system (Debian's `fonts-dejavu-core`); without
//! it no figure can be drawn and the functions say so (a run goes on without its figures).

use crate::analysis::Deposit;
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

/// What a snapshot shows.
pub struct Snapshot<'a> {
    /// Simulated time (s).
    pub time: Real,
    /// Grain centres (x, z) and radii (m).
    pub grains: &'a [(Real, Real, Real)],
    /// Flow arrows: (x, z, u, w) at sample points (m, m/s).
    pub arrows: &'a [(Real, Real, Real, Real)],
    /// Window shown: x from, x to, z from, z to (m).
    pub window: (Real, Real, Real, Real),
    /// Water depth (m).
    pub depth: Real,
}

fn draw_snapshot<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    s: &Snapshot,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let (x0, x1, z0, z1) = s.window;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("t = {:.2} s after release", s.time),
            ("sans-serif", 20),
        )
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(x0 * 100.0..x1 * 100.0, z0 * 100.0..z1 * 100.0)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("x (cm)")
        .y_desc("z (cm)")
        .draw()
        .map_err(|e| e.to_string())?;
    chart
        .draw_series(std::iter::once(PathElement::new(
            vec![(x0 * 100.0, s.depth * 100.0), (x1 * 100.0, s.depth * 100.0)],
            BLUE.mix(0.5),
        )))
        .map_err(|e| e.to_string())?;
    let px_per_cm = root.dim_in_pixel().0 as Real / ((x1 - x0) * 100.0);
    chart
        .draw_series(s.grains.iter().map(|&(x, z, r)| {
            Circle::new(
                (x * 100.0, z * 100.0),
                ((r * 100.0 * px_per_cm).max(1.0)) as i32,
                RGBColor(150, 100, 40).filled(),
            )
        }))
        .map_err(|e| e.to_string())?;
    let vmax = s
        .arrows
        .iter()
        .map(|a| (a.2 * a.2 + a.3 * a.3).sqrt())
        .fold(1e-9, Real::max);
    let spacing = if s.arrows.len() > 1 {
        ((s.arrows[1].0 - s.arrows[0].0).abs()).max(1e-3)
    } else {
        0.01
    };
    let scale = 0.9 * spacing / vmax * 100.0;
    chart
        .draw_series(
            s.arrows
                .iter()
                .filter(|a| a.2 != 0.0 || a.3 != 0.0)
                .map(|&(x, z, u, w)| {
                    PathElement::new(
                        vec![
                            (x * 100.0, z * 100.0),
                            (x * 100.0 + u * scale, z * 100.0 + w * scale),
                        ],
                        BLACK.mix(0.7),
                    )
                }),
        )
        .map_err(|e| e.to_string())?;
    root.present().map_err(|e| e.to_string())
}

/// Writes `stem.svg` and `stem.png` with a snapshot; returns the files written.
pub fn snapshot(s: &Snapshot, stem: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let (w, h) = (
        1000u32,
        ((1000.0 * (s.window.3 - s.window.2) / (s.window.1 - s.window.0)) as u32).clamp(200, 900),
    );
    svg_and_png!(stem, (w, h), |root| draw_snapshot(root, s))
}
