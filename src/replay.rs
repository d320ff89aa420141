//! Replay: turns the messages of a recording (or of a live run) into a Rerun view.
//!
//! World coordinates are the tank's (x along the floor, z up); Rerun's 2D views put +y down, so
//! everything is drawn at (x, −z). Entities, on the timelines `step` (coupling step) and `sim_time`
//! (simulated seconds after the release):
//! * `world/tank`, `world/water_surface` (static line strips), `world/barge` (sides and, while it
//!   slides open, the two bottom halves: `x0 − v t … xc − v t` and `xc + v t … x1 + v t`);
//! * `world/grains`: 2D points with their radii, coloured by speed |v| on a fixed scale 0 … 2 w_t
//!   (w_t the single-grain terminal speed of the scenario);
//! * `world/fluid/velocity`: arrows of the cell-centred velocity ((u_{i}+u_{i+1})/2, (w_j+w_{j+1})/2)
//!   every ~2 cm, drawn 0.2 s long (an arrow of 0.1 m/s is 2 cm);
//! * `world/fluid/solid_fraction`: the solid fraction φ = (ρ_m − ρ_w)/(ρ_s − ρ_w) of each cell as a
//!   colour image (√(φ/0.64) on a blue–yellow ramp), one pixel per cell, placed by a transform at
//!   the tank's origin with the cell size as scale;
//! * `plots/kinetic_energy` (J, Σ ½ m v² + ½ I ω², spheres m = ρ_s π d³/6, I = m d²/10),
//!   `plots/moving` (grains whose speed is at least `run.rest_speed`: the run rests when it has
//!   been 0 for `run.rest_duration`; in deep water one or two grains held aloft by the vortex pair
//!   are often the last),
//!   `plots/front_depth` (m below the surface of the 5th-percentile grain height, as
//!   [`crate::analysis`]), `plots/deposit_width/{extent,span95}` (m, over the grains resting on the
//!   bed: submerged, with a vertical contact force of at least half their submerged weight);
//! * at the last step, `world/deposit_profile` (line strip of the bin thicknesses) and
//!   `deposit/profile` (bar chart, mm per bin of one mean diameter) over every released grain;
//! * `scenario` (static text: the scenario TOML stored in the recording).

use crate::analysis;
use crate::cosim::messages::{FluidField, GrainStates};
use crate::math::{vector, Real};
use crate::record::{ReadError, ReadItem, Recorded, RecordingReader};
use crate::scenario::Scenario;
use std::collections::BTreeMap;
use std::io::Read;

/// Errors of a replay.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// Reading the recording.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The recording carries no usable scenario.
    #[error("{0}")]
    Scenario(String),
    /// A recorded message that cannot describe this scenario's dump.
    #[error("{0}")]
    Message(String),
    /// Rerun.
    #[error("rerun: {0}")]
    Rerun(String),
}

impl ReplayError {
    /// The error with the recording's name in front, unless it names it already (the reader's
    /// errors do): every error of a replay says which file it is about.
    fn in_file(self, label: &str) -> Self {
        let named = |m: String| {
            if m.contains(label) {
                m
            } else {
                format!("{label}: {m}")
            }
        };
        match self {
            ReplayError::Read(e) => ReplayError::Read(e),
            ReplayError::Scenario(m) => ReplayError::Scenario(named(m)),
            ReplayError::Message(m) => ReplayError::Message(named(m)),
            ReplayError::Rerun(m) => ReplayError::Rerun(named(m)),
        }
    }
}

fn rr<E: std::fmt::Display>(e: E) -> ReplayError {
    ReplayError::Rerun(e.to_string())
}

/// What a replay did.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct ReplayReport {
    /// Messages read from the recording, every topic.
    pub messages: u64,
    /// Bytes of MCAP read.
    pub bytes: u64,
    /// Log calls per entity path.
    pub entities: BTreeMap<String, u64>,
    /// Set when the file ended early: the warning.
    pub truncated: Option<String>,
    /// Last step shown.
    pub last_step: Option<u64>,
}

/// The layout the viewer opens on: the tank on the left over the deposit profile, the time series
/// and the scenario on the right.
pub fn blueprint() -> rerun::blueprint::Blueprint {
    use rerun::blueprint::{
        BarChartView, Blueprint, ContainerLike, Horizontal, Spatial2DView, TextDocumentView,
        TimeSeriesView, Vertical,
    };
    let left = Vertical::new([
        ContainerLike::from(Spatial2DView::new("Tank").with_origin("/world")),
        ContainerLike::from(BarChartView::new("Deposit profile (mm)").with_origin("/deposit")),
    ])
    .with_row_shares([3.0, 1.0]);
    let right = Vertical::new([
        ContainerLike::from(
            TimeSeriesView::new("Kinetic energy (J)").with_origin("/plots/kinetic_energy"),
        ),
        ContainerLike::from(
            TimeSeriesView::new("Grains moving (speed at least run.rest_speed)")
                .with_origin("/plots/moving"),
        ),
        ContainerLike::from(
            TimeSeriesView::new("Front depth (m)").with_origin("/plots/front_depth"),
        ),
        ContainerLike::from(
            TimeSeriesView::new("Deposit width (m)").with_origin("/plots/deposit_width"),
        ),
        ContainerLike::from(TextDocumentView::new("Scenario").with_origin("/scenario")),
    ]);
    Blueprint::new(Horizontal::new([left.into(), right.into()]).with_column_shares([2.0, 1.0]))
}

/// Turns messages into Rerun logs.
pub struct View {
    rec: rerun::RecordingStream,
    /// The scenario (shared, so that a frame can hold it while logging) and the top of the speed
    /// colour scale, 2 w_t.
    scenario: Option<(std::rc::Rc<Scenario>, Real)>,
    report: ReplayReport,
    last_grains: Option<GrainStates>,
    barge_open: bool,
    image_placed: bool,
}

fn y(z: Real) -> f32 {
    -(z as f32)
}

/// Blue → cyan → yellow ramp for s in [0, 1].
fn ramp(s: Real) -> [u8; 3] {
    let s = s.clamp(0.0, 1.0);
    let (r, g, b) = if s < 0.5 {
        let t = s / 0.5;
        (0.05, 0.1 + 0.7 * t, 0.5 + 0.4 * t)
    } else {
        let t = (s - 0.5) / 0.5;
        (0.05 + 0.95 * t, 0.8 + 0.15 * t, 0.9 - 0.8 * t)
    };
    [(r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8]
}

impl View {
    /// Logs into `rec`.
    pub fn new(rec: rerun::RecordingStream) -> Self {
        Self {
            rec,
            scenario: None,
            report: ReplayReport::default(),
            last_grains: None,
            barge_open: false,
            image_placed: false,
        }
    }

    fn count(&mut self, path: &str) {
        *self.report.entities.entry(path.to_string()).or_insert(0) += 1;
    }

    fn log<A: rerun::AsComponents + ?Sized>(
        &mut self,
        path: &str,
        a: &A,
    ) -> Result<(), ReplayError> {
        self.rec.log(path, a).map_err(rr)?;
        self.count(path);
        Ok(())
    }

    fn log_static<A: rerun::AsComponents + ?Sized>(
        &mut self,
        path: &str,
        a: &A,
    ) -> Result<(), ReplayError> {
        self.rec.log_static(path, a).map_err(rr)?;
        self.count(path);
        Ok(())
    }

    /// Sets the scenario: logs the static geometry and the scenario text.
    pub fn set_scenario(&mut self, s: Scenario) -> Result<(), ReplayError> {
        let (w, h) = (s.tank.width as f32, s.water.depth);
        let top = s.water.depth + s.barge.bottom_height + s.barge.wall_height + 0.02;
        self.log_static(
            "world/tank",
            &rerun::LineStrips2D::new([[[0.0, y(top)], [0.0, 0.0], [w, 0.0], [w, y(top)]]])
                .with_colors([rerun::Color::from_rgb(90, 90, 90)])
                .with_radii([0.002]),
        )?;
        self.log_static(
            "world/water_surface",
            &rerun::LineStrips2D::new([[[0.0, y(h)], [w, y(h)]]])
                .with_colors([rerun::Color::from_rgb(40, 120, 220)])
                .with_radii([0.0015]),
        )?;
        let text = format!("```toml\n{}\n```", s.to_toml());
        self.log_static(
            "scenario",
            &rerun::TextDocument::new(text).with_media_type(rerun::MediaType::markdown()),
        )?;
        let wt = s.fluid_force.drag.terminal_speed(
            s.grains.size.representative_diameter(),
            s.grains.density,
            s.water.density,
            s.water.kinematic_viscosity,
            s.water.gravity,
        );
        self.scenario = Some((std::rc::Rc::new(s), (2.0 * wt).max(1e-6)));
        Ok(())
    }

    fn scenario(&self) -> Result<std::rc::Rc<Scenario>, ReplayError> {
        self.scenario
            .as_ref()
            .map(|(s, _)| s.clone())
            .ok_or_else(|| {
                ReplayError::Scenario(
                    "the recording has no scenario.toml attachment before its first message".into(),
                )
            })
    }

    fn set_time(&self, step: u64, t: Real) {
        self.rec.set_time_sequence("step", step as i64);
        self.rec.set_duration_secs("sim_time", t);
    }

    /// Logs one message.
    pub fn message(&mut self, m: &Recorded) -> Result<(), ReplayError> {
        match m {
            Recorded::GrainStates(g) => self.grains(g)?,
            Recorded::FluidField(f) => self.field(f)?,
            Recorded::Finish(f) => {
                self.set_time(f.step, f.time);
                self.final_profile()?;
            }
            Recorded::FluidSamples(_) | Recorded::Hello(_) | Recorded::Clock(_) => {}
        }
        Ok(())
    }

    fn grains(&mut self, g: &GrainStates) -> Result<(), ReplayError> {
        let s = self.scenario()?;
        check_grains(g, &s)?;
        let vmax = self.scenario.as_ref().map_or(1.0, |(_, v)| *v);
        self.set_time(g.step, g.time);
        self.report.last_step = Some(g.step);
        let n = g.len();
        let pos: Vec<[f32; 2]> = (0..n).map(|i| [g.x[i] as f32, y(g.z[i])]).collect();
        let radii: Vec<f32> = g.diameter.iter().map(|d| 0.5 * *d as f32).collect();
        let colors: Vec<rerun::Color> = (0..n)
            .map(|i| {
                let v = g.vx[i].hypot(g.vz[i]);
                let [r, gg, b] = ramp(v / vmax);
                rerun::Color::from_rgb(r, gg, b)
            })
            .collect();
        self.log(
            "world/grains",
            &rerun::Points2D::new(pos)
                .with_radii(radii)
                .with_colors(colors)
                .with_draw_order(30.0),
        )?;
        // Barge.
        let b = &s.barge;
        let zb = s.water.depth + b.bottom_height;
        let (x0, xc, x1) = (
            b.center - 0.5 * b.inner_width,
            b.center,
            b.center + 0.5 * b.inner_width,
        );
        let top = zb + b.wall_height;
        let slide = b.opening_speed * g.time;
        let sliding = b.opening == crate::scenario::Opening::Sliding && slide < 0.5 * b.inner_width;
        if sliding || !self.barge_open {
            let mut strips: Vec<Vec<[f32; 2]>> = vec![
                vec![[x0 as f32, y(top)], [x0 as f32, y(zb)]],
                vec![[x1 as f32, y(top)], [x1 as f32, y(zb)]],
            ];
            if sliding {
                strips.push(vec![
                    [(x0 - slide) as f32, y(zb)],
                    [(xc - slide) as f32, y(zb)],
                ]);
                strips.push(vec![
                    [(xc + slide) as f32, y(zb)],
                    [(x1 + slide) as f32, y(zb)],
                ]);
            } else {
                self.barge_open = true;
            }
            self.log(
                "world/barge",
                &rerun::LineStrips2D::new(strips)
                    .with_colors([rerun::Color::from_rgb(150, 90, 40)])
                    .with_radii([0.002]),
            )?;
        }
        // Time series.
        let rw = s.water.density;
        let mut ke = 0.0;
        let mut moving = 0usize;
        let mut below = vec![];
        let mut bed = vec![];
        for i in 0..n {
            let d = g.diameter[i];
            let vol = std::f64::consts::PI * d * d * d / 6.0;
            let m = g.density[i] * vol;
            let speed2 = g.vx[i] * g.vx[i] + g.vz[i] * g.vz[i];
            ke += 0.5 * m * speed2 + 0.5 * (m * d * d / 10.0) * g.omega[i] * g.omega[i];
            if speed2.sqrt() >= s.run.rest_speed {
                moving += 1;
            }
            if g.z[i] < s.water.depth {
                below.push(vector(g.x[i], g.z[i]));
                let submerged = (g.density[i] - rw) * vol * s.water.gravity;
                if g.contact_fz[i] >= 0.5 * submerged {
                    bed.push((vector(g.x[i], g.z[i]), 0.5 * d, m));
                }
            }
        }
        self.log("plots/kinetic_energy", &rerun::Scalars::single(ke))?;
        self.log("plots/moving", &rerun::Scalars::single(moving as f64))?;
        if !below.is_empty() {
            let (front, _) = analysis::cloud_front_and_spread(&below);
            self.log(
                "plots/front_depth",
                &rerun::Scalars::single(s.water.depth - front),
            )?;
        }
        if !bed.is_empty() {
            let dep = analysis::deposit(&bed, s.grains.size.representative_diameter());
            self.log(
                "plots/deposit_width/extent",
                &rerun::Scalars::single(dep.widths.extent),
            )?;
            self.log(
                "plots/deposit_width/span95",
                &rerun::Scalars::single(dep.widths.span95),
            )?;
        }
        self.last_grains = Some(g.clone());
        Ok(())
    }

    fn field(&mut self, f: &FluidField) -> Result<(), ReplayError> {
        let s = self.scenario()?;
        self.set_time(f.step, f.time);
        let (nx, nz) = (f.nx as usize, f.nz as usize);
        if f.u.len() != (nx + 1) * nz || f.w.len() != nx * (nz + 1) || f.density.len() != nx * nz {
            tracing::warn!(
                step = f.step,
                "fluid field with inconsistent array lengths skipped"
            );
            return Ok(());
        }
        let rw = s.water.density;
        let rs = s.grains.density;
        let mut rgb = Vec::with_capacity(nx * nz * 3);
        for r in 0..nz {
            let j = nz - 1 - r;
            for i in 0..nx {
                let phi = ((f.density[j * nx + i] - rw) / (rs - rw)).max(0.0);
                rgb.extend_from_slice(&ramp((phi / 0.64).sqrt()));
            }
        }
        let path = "world/fluid/solid_fraction";
        if !self.image_placed {
            self.image_placed = true;
            self.rec
                .log_static(
                    path,
                    &rerun::Transform3D::from_translation_scale(
                        [0.0, y(nz as Real * f.dz), 0.0],
                        rerun::Scale3D::from([f.dx as f32, f.dz as f32, 1.0]),
                    ),
                )
                .map_err(rr)?;
        }
        self.log(
            path,
            &rerun::Image::from_rgb24(rgb, [nx as u32, nz as u32])
                .with_draw_order(-10.0)
                .with_opacity(0.8),
        )?;
        let stride = ((0.02 / f.dx).round() as usize).max(1);
        let (mut origins, mut vectors) = (vec![], vec![]);
        for j in (stride / 2..nz).step_by(stride) {
            for i in (stride / 2..nx).step_by(stride) {
                let u = 0.5 * (f.u[j * (nx + 1) + i] + f.u[j * (nx + 1) + i + 1]);
                let w = 0.5 * (f.w[j * nx + i] + f.w[(j + 1) * nx + i]);
                let (x, z) = ((i as Real + 0.5) * f.dx, (j as Real + 0.5) * f.dz);
                origins.push([x as f32, y(z)]);
                vectors.push([(0.2 * u) as f32, (-0.2 * w) as f32]);
            }
        }
        self.log(
            "world/fluid/velocity",
            &rerun::Arrows2D::from_vectors(vectors)
                .with_origins(origins)
                .with_colors([rerun::Color::from_rgb(220, 60, 60)])
                .with_draw_order(20.0),
        )?;
        Ok(())
    }

    /// The deposit profile of the last grain states (all released grains).
    fn final_profile(&mut self) -> Result<(), ReplayError> {
        let Some(g) = self.last_grains.take() else {
            return Ok(());
        };
        let s = self.scenario()?;
        let grains: Vec<_> = (0..g.len())
            .filter(|&i| g.z[i] < s.water.depth)
            .map(|i| {
                let d = g.diameter[i];
                let m = g.density[i] * std::f64::consts::PI * d * d * d / 6.0;
                (vector(g.x[i], g.z[i]), 0.5 * d, m)
            })
            .collect();
        if grains.is_empty() {
            return Ok(());
        }
        let dep = analysis::deposit(&grains, s.grains.size.representative_diameter());
        let mut strip = vec![];
        for (k, t) in dep.thickness.iter().enumerate() {
            let xa = dep.x0 + k as Real * dep.bin_width;
            strip.push([xa as f32, y(*t)]);
            strip.push([(xa + dep.bin_width) as f32, y(*t)]);
        }
        self.log(
            "world/deposit_profile",
            &rerun::LineStrips2D::new([strip])
                .with_colors([rerun::Color::from_rgb(240, 200, 40)])
                .with_radii([0.001]),
        )?;
        let mm: Vec<f64> = dep.thickness.iter().map(|t| t * 1e3).collect();
        self.log("deposit/profile", &rerun::BarChart::new(mm))?;
        Ok(())
    }

    /// Ends the view (draws the final profile if no `Finish` came) and returns the report.
    pub fn finish(mut self) -> Result<ReplayReport, ReplayError> {
        if let Some(step) = self.last_grains.as_ref().map(|g| (g.step, g.time)) {
            self.set_time(step.0, step.1);
            self.final_profile()?;
        }
        self.rec.flush_blocking().map_err(rr)?;
        Ok(self.report)
    }

    /// Mutable access to the report (for byte and message counts).
    pub fn report_mut(&mut self) -> &mut ReplayReport {
        &mut self.report
    }
}

/// Refuses grain states that no run of `s` can produce: a wrong length or a non-finite value
/// (the contract's own check), a grain far outside the tank (more than one tank width beyond a
/// side wall, below the floor by more than a tank width, or above the barge by as much), or a
/// diameter that is not positive or exceeds the tank. Such values come only from a damaged file;
/// analysing them would ask for absurd amounts of memory (a deposit binned over 10^300 m).
fn check_grains(g: &GrainStates, s: &Scenario) -> Result<(), ReplayError> {
    g.validate_recorded()
        .map_err(|e| ReplayError::Message(format!("grain states: {e}")))?;
    let w = s.tank.width;
    let top = s.water.depth + s.barge.bottom_height + s.barge.wall_height;
    let (xlo, xhi, zlo, zhi) = (-w, 2.0 * w, -w, top + w);
    for i in 0..g.len() {
        let (x, z, d) = (g.x[i], g.z[i], g.diameter[i]);
        if !(xlo..=xhi).contains(&x) || !(zlo..=zhi).contains(&z) {
            return Err(ReplayError::Message(format!(
                "grain states at step {}: grain {} at (x, z) = ({x:e}, {z:e}) m lies far outside \
                 the {w} m tank; the recording is damaged",
                g.step, g.ids[i]
            )));
        }
        if !(d > 0.0 && d <= w) {
            return Err(ReplayError::Message(format!(
                "grain states at step {}: grain {} has diameter {d:e} m (the tank is {w} m wide); \
                 the recording is damaged",
                g.step, g.ids[i]
            )));
        }
    }
    Ok(())
}

/// Replays a recording into `rec`; `progress(bytes_read)` is called as it goes. A truncated file
/// replays what it holds; the warning is in the report.
pub fn replay<R: Read>(
    reader: RecordingReader<R>,
    rec: rerun::RecordingStream,
    progress: &mut dyn FnMut(u64),
) -> Result<ReplayReport, ReplayError> {
    let label = reader.label().to_string();
    replay_items(reader, rec, progress).map_err(|e| e.in_file(&label))
}

fn replay_items<R: Read>(
    mut reader: RecordingReader<R>,
    rec: rerun::RecordingStream,
    progress: &mut dyn FnMut(u64),
) -> Result<ReplayReport, ReplayError> {
    let mut view = View::new(rec);
    let mut last_progress = 0;
    while let Some(item) = reader.next_item()? {
        match item {
            ReadItem::Attachment { name, data } if name == "scenario.toml" => {
                let text = String::from_utf8(data).map_err(|_| {
                    ReplayError::Scenario("the scenario.toml attachment is not UTF-8".into())
                })?;
                let s =
                    Scenario::from_toml(&text, "the recording's scenario.toml").map_err(|e| {
                        ReplayError::Scenario(format!(
                            "the scenario stored in the recording is not valid: {e}"
                        ))
                    })?;
                view.set_scenario(s)?;
            }
            ReadItem::Message { message, .. } => view.message(&message)?,
            _ => {}
        }
        if reader.bytes_read - last_progress >= 1 << 20 {
            last_progress = reader.bytes_read;
            progress(reader.bytes_read);
        }
    }
    progress(reader.bytes_read);
    let (messages, bytes, truncated) = (reader.messages, reader.bytes_read, reader.truncated);
    let r = view.report_mut();
    r.messages = messages;
    r.bytes = bytes;
    r.truncated = truncated;
    view.finish()
}
