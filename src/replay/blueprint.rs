//! The viewer's layout, sent with every replay and live view: Rerun's blueprint store, written with
//! its archetypes directly (the SDK's view builders set neither a 2D view's bounds nor a plot's time
//! axis). Ids are fixed (`dumpsim` and a counter), so the same scenario gives the same layout bits.
//!
//! The layout: the tank across the top, framed on the dump ([`Frame`]) with fixed bounds; below it
//! the deposit profile, the four time series in a grid (one time axis, linked, from the release to
//! the end) and the scenario text. A 3D run's top row holds the spheres in 3D beside the vertical
//! section, and its lower row starts with the deposit seen from above.

use super::Frame;
use crate::math::Real;
use rerun::external::re_sdk_types::blueprint::{archetypes as bp, components as bc};
use rerun::external::re_sdk_types::datatypes;
use rerun::{AsComponents, RecordingStream, RecordingStreamResult};

/// A view or a container of the layout.
enum Part {
    View {
        class: &'static str,
        name: String,
        origin: &'static str,
        /// Properties: (archetype name, its components).
        properties: Vec<(&'static str, Vec<rerun::SerializedComponentBatch>)>,
    },
    Container {
        kind: bc::ContainerKind,
        children: Vec<Part>,
        shares: Vec<f32>,
        grid_columns: Option<u32>,
    },
}

fn view(class: &'static str, name: impl Into<String>, origin: &'static str) -> Part {
    Part::View {
        class,
        name: name.into(),
        origin,
        properties: vec![],
    }
}

fn with(mut part: Part, name: &'static str, archetype: &dyn AsComponents) -> Part {
    if let Part::View { properties, .. } = &mut part {
        properties.push((name, archetype.as_serialized_batches()));
    }
    part
}

fn container(kind: bc::ContainerKind, children: Vec<Part>, shares: &[f32]) -> Part {
    Part::Container {
        kind,
        children,
        shares: shares.to_vec(),
        grid_columns: None,
    }
}

/// A uuid of the layout: `dumpsim` and a counter, printed as Rerun parses it.
fn uuid(k: u8) -> ([u8; 16], String) {
    let mut b = *b"dumpsim-layout-\0";
    b[15] = k;
    let h: String = b.iter().map(|x| format!("{x:02x}")).collect();
    let s = format!(
        "{}-{}-{}-{}-{}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    );
    (b, s)
}

/// Logs `part` and its children; returns its blueprint path.
fn log_part(
    rec: &RecordingStream,
    part: &Part,
    next: &mut u8,
) -> RecordingStreamResult<([u8; 16], String)> {
    let (bytes, id) = uuid(*next);
    *next += 1;
    match part {
        Part::View {
            class,
            name,
            origin,
            properties,
        } => {
            let path = format!("view/{id}");
            rec.log(
                format!("{path}/ViewContents"),
                &bp::ViewContents::new([bc::QueryExpression("$origin/**".into())]),
            )?;
            rec.log(
                path.as_str(),
                &bp::ViewBlueprint::new(bc::ViewClass((*class).into()))
                    .with_display_name(name.as_str())
                    .with_space_origin(*origin),
            )?;
            for (prop, batches) in properties {
                rec.log_serialized_batches(
                    format!("{path}/{prop}"),
                    false,
                    batches.iter().cloned(),
                )?;
            }
            Ok((bytes, path))
        }
        Part::Container {
            kind,
            children,
            shares,
            grid_columns,
        } => {
            let mut paths = vec![];
            for c in children {
                paths.push(log_part(rec, c, next)?.1);
            }
            let path = format!("container/{id}");
            let mut arch = bp::ContainerBlueprint::new(*kind).with_contents(
                paths
                    .iter()
                    .map(|p| bc::IncludedContent(datatypes::EntityPath::from(p.as_str()))),
            );
            if !shares.is_empty() {
                let s = shares.iter().map(|&x| datatypes::Float32(x));
                arch = match kind {
                    bc::ContainerKind::Horizontal => arch.with_col_shares(s.map(bc::ColumnShare)),
                    _ => arch.with_row_shares(s.map(bc::RowShare)),
                };
            }
            if let Some(n) = grid_columns {
                arch = arch.with_grid_columns(bc::GridColumns(datatypes::UInt32(*n)));
            }
            rec.log(path.as_str(), &arch)?;
            Ok((bytes, path))
        }
    }
}

/// The layout of a dump's view (`three`: a 3D run, with the spheres in 3D beside the vertical
/// section and the deposit seen from above beside its profile).
fn layout(frame: &Frame, rest_speed: Real, three: bool) -> Part {
    let bounds = bp::VisualBounds2D::new(bc::VisualBounds2D(datatypes::Range2D {
        x_range: [frame.x0, frame.x1].into(),
        y_range: [-frame.z1, -frame.z0].into(),
    }));
    // One range for every plot: from the release to the last data (every series runs to the end).
    let axis = bp::TimeAxis::new()
        .with_link(bc::LinkAxis::LinkToGlobal)
        .with_view_range(bc::TimeRange(datatypes::TimeRange {
            start: datatypes::TimeRangeBoundary::Absolute(datatypes::TimeInt(0)),
            end: datatypes::TimeRangeBoundary::Infinite,
        }));
    let plot = |name: String, origin: &'static str| {
        with(view("TimeSeries", name, origin), "TimeAxis", &axis)
    };
    let plots = Part::Container {
        kind: bc::ContainerKind::Grid,
        children: vec![
            plot(
                "Kinetic energy of the grains (mJ)".into(),
                "/plots/kinetic_energy",
            ),
            plot(
                format!("Grains moving faster than {:.0} mm/s", rest_speed * 1e3),
                "/plots/moving",
            ),
            plot(
                "Depth of the cloud's front below the surface (cm)".into(),
                "/plots/front_depth",
            ),
            plot("Deposit width (cm)".into(), "/plots/deposit_width"),
        ],
        shares: vec![],
        grid_columns: Some(2),
    };
    let section = if three {
        "Vertical section: every sphere projected on x-z, over the flow in the tank's mid-plane"
    } else {
        "Tank: grains coloured by speed over the water speed"
    };
    let tank = with(view("2D", section, "/world"), "VisualBounds2D", &bounds);
    let profile = view(
        "BarChart",
        if three {
            "Deposit thickness averaged along y (mm) against x from the release centre (cm)"
        } else {
            "Deposit thickness (mm) against x from the release centre (cm)"
        },
        "/deposit",
    );
    let scenario = view("TextDocument", "Scenario", "/scenario");
    if !three {
        let below = container(
            bc::ContainerKind::Horizontal,
            vec![profile, plots, scenario],
            &[2.0, 3.0, 1.0],
        );
        return container(bc::ContainerKind::Vertical, vec![tank, below], &[3.0, 2.0]);
    }
    let top = container(
        bc::ContainerKind::Horizontal,
        vec![
            view(
                "3D",
                "Spheres in 3D, to scale, coloured by speed; tank, water surface and barge",
                "/world3d",
            ),
            tank,
        ],
        &[1.0, 1.0],
    );
    let map = view(
        "2D",
        "Deposit seen from above (x right, y up)",
        "/deposit_map",
    );
    let below = container(
        bc::ContainerKind::Horizontal,
        vec![map, profile, plots, scenario],
        &[2.0, 2.0, 3.0, 1.0],
    );
    container(bc::ContainerKind::Vertical, vec![top, below], &[3.0, 2.0])
}

/// Sends the layout for `frame` through `rec`, made active and default for the application.
pub fn send(
    rec: &RecordingStream,
    frame: &Frame,
    rest_speed: Real,
    three: bool,
) -> RecordingStreamResult<()> {
    let app = rec
        .store_info()
        .map(|i| i.application_id().clone())
        .unwrap_or_else(|| "dumpsim".into());
    let (b, storage) = rerun::RecordingStreamBuilder::new(app)
        .blueprint()
        .memory()?;
    b.set_time_sequence("blueprint", 0);
    let mut next = 0;
    let (root, _) = log_part(&b, &layout(frame, rest_speed, three), &mut next)?;
    b.log(
        "viewport",
        &bp::ViewportBlueprint::new()
            .with_root_container(bc::RootContainer(datatypes::Uuid::from(root)))
            .with_auto_layout(false)
            .with_auto_views(false),
    )?;
    let msgs = storage.take();
    if let Some(id) = msgs.first().map(|m| m.store_id().clone()) {
        rec.send_blueprint(
            msgs,
            rerun::external::re_log_types::BlueprintActivationCommand {
                blueprint_id: id,
                make_active: true,
                make_default: true,
            },
        );
    }
    Ok(())
}
