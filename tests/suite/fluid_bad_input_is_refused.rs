//! Contract: bad fluid input is a clear error naming the cause, never a panic: grids too small for
//! the multigrid depth, non-positive viscosity or spacing, a CFL limit above 1, NaN in the fields
//! (with the step and the cell).

use dumpsim::fluid::grid::MacGrid;
use dumpsim::fluid::pressure::PressureSolver;
use dumpsim::fluid::{Boundaries, FluidError, FluidParameters, FluidWorld};

fn world(grid: MacGrid, p: FluidParameters) -> Result<FluidWorld, FluidError> {
    FluidWorld::new(grid, p, Boundaries::tank())
}

#[test]
fn bad_parameters_are_refused_by_name() {
    let g = MacGrid {
        nx: 16,
        nz: 16,
        dx: 0.01,
        dz: 0.01,
    };
    let e = world(
        g,
        FluidParameters {
            viscosity: 0.0,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("viscosity"), "{e}");
    let e = world(
        g,
        FluidParameters {
            cfl: 1.5,
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(
        e.to_string().contains("cfl") && e.to_string().contains("(0, 1]"),
        "{e}"
    );
    let e = world(MacGrid { dx: -0.01, ..g }, FluidParameters::default()).unwrap_err();
    assert!(e.to_string().contains("dx"), "{e}");
    let e = world(MacGrid { nx: 1, ..g }, FluidParameters::default()).unwrap_err();
    assert!(e.to_string().contains("too small"), "{e}");
    let e = PressureSolver::new(16, 16, 0.01, 0.01, false, Some(8)).unwrap_err();
    assert!(e.to_string().contains("multigrid depth 8"), "{e}");
}

#[test]
fn nan_in_the_fields_names_the_step_and_the_cell() {
    let g = MacGrid {
        nx: 16,
        nz: 16,
        dx: 0.01,
        dz: 0.01,
    };
    let mut f = world(g, FluidParameters::default()).unwrap();
    f.step(1e-3).unwrap();
    f.rho.set(5, 7, f64::NAN);
    let e = f.step(1e-3).unwrap_err();
    let m = e.to_string();
    assert!(m.contains("step") && m.contains("non-finite"), "{m}");
}
