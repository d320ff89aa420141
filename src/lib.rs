//! dumpsim: soil dumped from a barge into water, simulated with the Discrete Element Method for the
//! grains coupled to a MAC-method fluid solver (Shigematsu, Oda & Ujimoto; see `../shared/PAPER.md`).
//!
//! The physics core (`dem`, `coupling`, `scenario`, `analysis`) is pure and deterministic: no
//! transport, no clock, no threads, no unseeded randomness. Same scenario and seed, same bits.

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
