//! dumpsim: soil dumped from a barge into water, simulated with the Discrete Element Method for the
//! grains coupled to a MAC-method fluid solver (Shigematsu, Oda & Ujimoto; the model, its equations
//! and sources: `docs/model.md`).
//!
//! The modules in layers, each using only its own layer and those below (checked by the test
//! `physics_core_imports_no_transport_clock_or_threads`), from the top:
//!
//! ```text
//! transport · record · replay · nodes
//! cosim · threads
//! scenario · report · calendar
//! core: math rng digest work analysis dem fluid coupling
//! ```
//!
//! The physics core is pure and deterministic: no transport, no clock, no threads, no unseeded
//! randomness. Same scenario and seed, same bits.

/// `assert!` in builds with debug assertions or the `checked` feature (the test suite builds with
/// it), nothing otherwise: the bounds that the SAFETY arguments of unchecked reads rest on, checked
/// wherever the suite runs that code, at no cost in the release binary.
macro_rules! checked_assert {
    ($($t:tt)*) => {
        if cfg!(any(debug_assertions, feature = "checked")) {
            assert!($($t)*);
        }
    };
}
pub(crate) use checked_assert;

pub mod analysis;
pub mod calendar;
pub mod cosim;
pub mod coupling;
pub mod dem;
pub mod digest;
pub mod fluid;
pub mod math;
pub mod nodes;
pub mod record;
pub mod replay;
pub mod report;
pub mod rng;
pub mod scenario;
pub mod threads;
pub mod transport;
pub mod work;
