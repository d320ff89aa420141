//! The choices a scenario (or a flag mapped onto it) makes about the coupling: how the grains drive
//! the fluid (docs/model.md §2.4 and the decision on momentum coupling), which fluid model a fluid
//! node runs, and whether the exchange in time is serial or parallel (docs/model.md §3). They live
//! here, below `cosim`, because the scenario file names them; `cosim` acts on them and the command
//! line maps its flags onto them through [`Choice`].

use serde::{Deserialize, Serialize};

/// An enum spelled on the command line and in scenario files by the same lower-case names.
pub trait Choice: Sized + Copy + 'static {
    /// Every value with its name, in the order help texts list them.
    const NAMES: &'static [(&'static str, Self)];

    /// The name of `self`.
    fn name(self) -> &'static str
    where
        Self: PartialEq,
    {
        Self::NAMES
            .iter()
            .find(|(_, v)| *v == self)
            .map_or("?", |(n, _)| n)
    }

    /// The value named `s`, or an error listing the names.
    fn parse(s: &str) -> Result<Self, String> {
        Self::NAMES
            .iter()
            .find(|(n, _)| *n == s)
            .map(|(_, v)| *v)
            .ok_or_else(|| {
                let names: Vec<&str> = Self::NAMES.iter().map(|(n, _)| *n).collect();
                format!("`{s}` is not one of {}", names.join(", "))
            })
    }
}

/// Which fluid model a fluid node runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum FluidModel {
    /// The MAC solver of the scenario (docs/model.md §2), coupled as the scenario says.
    #[default]
    Mac,
    /// Quiescent water: zero velocity and water density at every grain, whatever the grains do —
    /// the classical "DEM in still water" baseline (the same as `coupling.mode = "none"`).
    Still,
}

impl Choice for FluidModel {
    const NAMES: &'static [(&'static str, Self)] = &[("mac", Self::Mac), ("still", Self::Still)];
}

/// How the grains drive the fluid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CouplingMode {
    /// The paper's model: the mixture density drives the flow.
    Density,
    /// Reaction of the fluid forces on the grains (the default: the consistent two-way exchange).
    #[default]
    Momentum,
    /// No feedback: the fluid stays at rest (the DEM in still water).
    None,
}

impl Choice for CouplingMode {
    const NAMES: &'static [(&'static str, Self)] = &[
        ("density", Self::Density),
        ("momentum", Self::Momentum),
        ("none", Self::None),
    ];
}

/// Serial or parallel exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Exchange {
    /// The fluid advances with the grains of the end of the interval (docs/model.md default).
    #[default]
    Serial,
    /// Both advance at once; the fluid lags one interval.
    Parallel,
}

impl Choice for Exchange {
    const NAMES: &'static [(&'static str, Self)] =
        &[("serial", Self::Serial), ("parallel", Self::Parallel)];
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names a flag accepts are the names a scenario file accepts (serde's spelling).
    fn names_match_serde<T: Choice + PartialEq + std::fmt::Debug + Serialize>() {
        for &(n, v) in T::NAMES {
            assert_eq!(toml::Value::try_from(v).unwrap().as_str(), Some(n));
            assert_eq!(T::parse(n).unwrap(), v);
            assert_eq!(v.name(), n);
        }
        let e = T::parse("bogus").unwrap_err();
        assert!(e.contains(T::NAMES[0].0), "{e}");
    }

    #[test]
    fn flag_names_are_the_scenario_file_names() {
        names_match_serde::<FluidModel>();
        names_match_serde::<CouplingMode>();
        names_match_serde::<Exchange>();
    }
}
