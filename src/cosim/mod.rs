//! Co-simulation of the DEM and the fluid: the exchanged messages, the lockstep protocol as state
//! machines without I/O, the two sides, and the in-process driver that runs them (docs/model.md §3).

pub mod checkpoint;
pub mod driver;
pub mod dump3;
pub mod fluid_side;
pub mod legacy;
pub mod messages;
pub mod parts;
pub mod protocol;
pub mod side3;
pub mod three;
pub mod topics;
pub mod wire;
