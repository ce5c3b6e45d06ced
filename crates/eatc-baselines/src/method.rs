//! The registry of training methods: EAT-C, its ablations and the baselines,
//! by the names `eatc train --method` and sweep files use.

use eatc_core::trainer::Components;
use serde::{Deserialize, Serialize};

/// The training method: EAT-C, its ablations (paper Table 2) and the baselines
/// (paper §5, docs/DESIGN.md §6). Ablations are switches of the same trainer
/// ([`Method::components`]); baselines either drive the trainer through an
/// [`eatc_core::trainer::Teacher`] or are strategies of their own (this
/// crate's modules), all behind [`eatc_core::trainer::Strategy`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Full EAT-C: planner (depth K) and environment generator. Default.
    #[default]
    Eatc,
    /// EAT-C without the environment generator.
    NoEg,
    /// EAT-C without the planner: layer 0 only, generator on.
    NoPlanner,
    /// Plain goal-conditioned SAC: neither planner nor generator.
    Sac,
    /// SGT-PG (Jurgenson 2020): the sub-goal tree planner trained on the costs
    /// of the agent following its bottom layer; no generator, no bottom-up
    /// curriculum, no REACH.
    SgtPg,
    /// ALP-GMM (Portelas 2019) over the environment parameters θ.
    AlpGmm,
    /// ALP-GMM controlling θ and the task's start, object and goal (paper Table 11).
    AlpGmmAll,
    /// POET (Wang 2019) adapted to SAC: a population of environment–agent pairs.
    Poet,
    /// EAT-C with its generator replaced by POET's environment mutation (paper Table 10).
    EatcEgPoet,
    /// Ecological RL (Co-Reyes 2020): non-episodic training in a changing environment.
    Ecological,
    /// Hierarchical RL: a high-level policy proposing sub-goals every c steps.
    Hrl,
    /// Value-disagreement goal curriculum (Zhang et al. 2020).
    Vds,
}

impl Method {
    /// All methods: the paper's Table 2 order, then the baselines.
    pub const ALL: [Method; 12] = [
        Method::Eatc,
        Method::NoEg,
        Method::NoPlanner,
        Method::Sac,
        Method::SgtPg,
        Method::AlpGmm,
        Method::AlpGmmAll,
        Method::Poet,
        Method::EatcEgPoet,
        Method::Ecological,
        Method::Hrl,
        Method::Vds,
    ];

    /// The parts of the EAT-C trainer the method runs: the generator for
    /// EAT-C, `no-planner` and `eatc-eg-poet`; the planner for EAT-C,
    /// `no-eg`, `sgt-pg` and `eatc-eg-poet`; the bottom-up curriculum for
    /// every method but `sgt-pg`. A baseline with a strategy of its own
    /// (POET, Ecological RL, hierarchical RL) runs neither planner nor
    /// generator.
    pub fn components(self) -> Components {
        use Method::*;
        Components {
            planner: matches!(self, Eatc | NoEg | SgtPg | EatcEgPoet),
            generator: matches!(self, Eatc | NoPlanner | EatcEgPoet),
            bottom_up: self != SgtPg,
        }
    }

    /// Whether the method is a strategy of its own with its own test
    /// protocol (POET, Ecological RL, hierarchical RL) rather than a run of
    /// the EAT-C trainer: it builds its agents' inputs itself (one goal
    /// slot), always tests with deterministic actions, and its test
    /// episodes cannot be recorded through the trainer.
    pub fn own_protocol(self) -> bool {
        matches!(self, Method::Poet | Method::Hrl | Method::Ecological)
    }

    /// The name used on the command line, in config files and in run folders.
    pub fn name(self) -> &'static str {
        match self {
            Method::Eatc => "eatc",
            Method::NoEg => "no-eg",
            Method::NoPlanner => "no-planner",
            Method::Sac => "sac",
            Method::SgtPg => "sgt-pg",
            Method::AlpGmm => "alp-gmm",
            Method::AlpGmmAll => "alp-gmm-all",
            Method::Poet => "poet",
            Method::EatcEgPoet => "eatc-eg-poet",
            Method::Ecological => "ecological",
            Method::Hrl => "hrl",
            Method::Vds => "vds",
        }
    }
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Method::ALL
            .into_iter()
            .find(|m| m.name() == s)
            .ok_or_else(|| {
                let names: Vec<_> = Method::ALL.iter().map(|m| m.name()).collect();
                format!("unknown method `{s}`; known: {}", names.join(", "))
            })
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The switches of every method, (planner, generator, bottom-up).
    #[test]
    fn components_are_the_methods_switches() {
        let want = [
            (Method::Eatc, (true, true, true)),
            (Method::NoEg, (true, false, true)),
            (Method::NoPlanner, (false, true, true)),
            (Method::Sac, (false, false, true)),
            (Method::SgtPg, (true, false, false)),
            (Method::AlpGmm, (false, false, true)),
            (Method::AlpGmmAll, (false, false, true)),
            (Method::Poet, (false, false, true)),
            (Method::EatcEgPoet, (true, true, true)),
            (Method::Ecological, (false, false, true)),
            (Method::Hrl, (false, false, true)),
            (Method::Vds, (false, false, true)),
        ];
        assert_eq!(want.map(|(m, _)| m), Method::ALL);
        for (m, (planner, generator, bottom_up)) in want {
            let c = m.components();
            assert_eq!(
                (c.planner, c.generator, c.bottom_up),
                (planner, generator, bottom_up),
                "{m}"
            );
            assert_eq!(c.uses_reach(), planner && bottom_up, "{m}");
        }
        assert_eq!(Method::default().components(), Components::default());
    }

    #[test]
    fn names_parse_back_and_serialise_as_themselves() {
        for m in Method::ALL {
            assert_eq!(m.name().parse::<Method>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
            assert_eq!(serde_json::from_str::<Method>(&json).unwrap(), m);
        }
        let e = "poet-ish".parse::<Method>().unwrap_err();
        assert!(
            e.starts_with("unknown method `poet-ish`; known: eatc, no-eg, no-planner, sac, sgt-pg"),
            "{e}"
        );
    }
}
