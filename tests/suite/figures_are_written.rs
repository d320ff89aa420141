//! Contract: the deposit-profile figure, the snapshot (flow speed under the grains with a colour key
//! whose range is the round number above the largest speed) and the descent figure (front and spread
//! beside the single grain's line) are written as SVG and PNG of the stated size, holding the curves
//! asked for. Without the DejaVu font the figures cannot be drawn and the
//! test fails, showing the error a user would see (it names the package); the test command installs
//! the font, so a pass means the figures were really drawn.

use dumpsim::analysis::deposit;
use dumpsim::analysis::CloudSample;
use dumpsim::math::vector;
use dumpsim::report::{
    deposit_profiles, descent, snapshot, Descent, ProfileCurve, ReportError, Snapshot, SpeedField,
};

#[test]
fn profile_and_snapshot_figures_are_svg_and_png() {
    let dir = std::env::temp_dir().join(format!("dumpsim-fig-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let grains: Vec<_> = (0..40)
        .map(|k| (vector(0.9 + 0.005 * k as f64, 0.0015), 0.0015, 1e-4))
        .collect();
    let d = deposit(&grains, 0.003);
    let curves = [ProfileCurve {
        label: "h = 10 cm".into(),
        deposit: &d,
    }];
    match deposit_profiles(&curves, 1.0, &dir.join("profile")) {
        Err(ReportError::NoFont(m)) => {
            panic!("no figure could be drawn: {m} (scripts/test.sh installs fonts-dejavu-core)")
        }
        Err(e) => panic!("{e}"),
        Ok(files) => {
            assert_eq!(files.len(), 2);
            let svg = std::fs::read_to_string(&files[0]).unwrap();
            assert!(
                svg.starts_with("<svg")
                    && svg.contains("h = 10 cm")
                    && svg.contains("thickness (cm)")
            );
            let png = std::fs::read(&files[1]).unwrap();
            assert_eq!(&png[1..4], b"PNG");
            let (w, h) = (
                u32::from_be_bytes(png[16..20].try_into().unwrap()),
                u32::from_be_bytes(png[20..24].try_into().unwrap()),
            );
            assert_eq!((w, h), (900, 500));
        }
    }
    let g: Vec<_> = grains.iter().map(|g| (g.0.x, g.0.y, g.1)).collect();
    let arrows = vec![(1.0, 0.05, 0.01, -0.02), (1.02, 0.05, -0.01, 0.0)];
    // Speeds on a 4 × 2 patch of 5 mm cells: the largest, 0.0224 m/s (the first arrow), puts the
    // key's top at 2.5 cm/s, the round number above it.
    let speed = [0.0, 0.005, 0.01, 0.015, 0.02, 0.02, 0.0, 0.0];
    let s = Snapshot {
        time: 0.3,
        grains: &g,
        arrows: &arrows,
        speed: Some(SpeedField {
            origin: (0.99, 0.04),
            cell: (0.005, 0.005),
            nx: 4,
            speed: &speed,
        }),
        window: (0.8, 1.2, 0.0, 0.18),
        depth: 0.1,
    };
    let files = snapshot(&s, &dir.join("snap")).unwrap();
    let svg = std::fs::read_to_string(&files[0]).unwrap();
    assert!(svg.contains("t = 0.30 s"));
    assert!(
        svg.contains("speed (cm/s)"),
        "no colour key in the snapshot"
    );
    assert!(
        svg.contains("= 2.5 cm/s"),
        "the key's range is not 2.5 cm/s"
    );

    let series: Vec<CloudSample> = (0..=50)
        .map(|k| CloudSample {
            time: 0.01 * k as f64,
            released: 300,
            front_depth: (0.25 * 0.01 * k as f64).min(0.1),
            spread: 0.05 + 0.002 * k as f64,
            kinetic_energy: 0.0,
            resting: 0,
        })
        .collect();
    let d = Descent {
        series: &series,
        depth: 0.1,
        terminal_speed: 0.1782,
        label: "test".into(),
    };
    let files = descent(&d, &dir.join("descent")).unwrap();
    assert_eq!(files.len(), 2);
    let svg = std::fs::read_to_string(&files[0]).unwrap();
    assert!(svg.contains("front depth (cm)") && svg.contains("spread (cm)"));
    assert!(svg.contains("w_t = 17.8 cm/s"), "no single-grain line");
}
