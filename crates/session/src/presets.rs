//! The configuration presets of the repository's `presets/` folder, built
//! into the binary so that they work from any directory: the paper's own
//! learner, and the variant blimps no default was tuned for.

use crate::config::{Config, ConfigError};

/// The paper's learner (`presets/paper.toml`): 1 s, plain epsilon-greedy,
/// gamma 0.8, theta 0.1, merge distance 0.01, a refit every 100 returns, the
/// paper's safety rule, the GP with no trend under it.
pub const PAPER: Preset = Preset {
    name: "presets/paper.toml",
    toml: include_str!("../../../presets/paper.toml"),
};

/// Variant blimps (`presets/blimps/*.toml`): each changes only `[sim]`.
pub const BLIMPS: [Preset; 3] = [
    Preset {
        name: "presets/blimps/large-heavy.toml",
        toml: include_str!("../../../presets/blimps/large-heavy.toml"),
    },
    Preset {
        name: "presets/blimps/small-light.toml",
        toml: include_str!("../../../presets/blimps/small-light.toml"),
    },
    Preset {
        name: "presets/blimps/leaky-payload.toml",
        toml: include_str!("../../../presets/blimps/leaky-payload.toml"),
    },
];

/// One step of the ablation ladder from the paper's learner to the default
/// (`presets/ladder/`): the step before it with the fields `changes` set to
/// the default learner's.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LadderStep {
    /// The step's configuration file.
    pub preset: Preset,
    /// The fields it changes from the step before, `section.field`.
    pub changes: &'static [&'static str],
}

impl LadderStep {
    /// `prior-mean` for `presets/ladder/01-prior-mean.toml`.
    pub fn short_name(&self) -> &'static str {
        let name = self.preset.short_name();
        name.split_once('-').map_or(name, |(_, rest)| rest)
    }
}

/// The ablation ladder, in order: [`PAPER`] is the step before the first,
/// and the last is the default learner. `blimp experiment ladder` flies
/// every step.
pub const LADDER: [LadderStep; 13] = [
    LadderStep {
        preset: Preset {
            name: "presets/ladder/01-prior-mean.toml",
            toml: include_str!("../../../presets/ladder/01-prior-mean.toml"),
        },
        changes: &["gp.prior_mean"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/02-period.toml",
            toml: include_str!("../../../presets/ladder/02-period.toml"),
        },
        changes: &[
            "learn.control_period_s",
            "learn.gamma",
            "learn.hold_decision_period_s",
        ],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/03-hold-decisions.toml",
            toml: include_str!("../../../presets/ladder/03-hold-decisions.toml"),
        },
        changes: &["learn.hold_decision_period_s"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/04-previous-command.toml",
            toml: include_str!("../../../presets/ladder/04-previous-command.toml"),
        },
        changes: &["gp.previous_action"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/05-trend.toml",
            toml: include_str!("../../../presets/ladder/05-trend.toml"),
        },
        changes: &["gp.trend"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/06-exploration.toml",
            toml: include_str!("../../../presets/ladder/06-exploration.toml"),
        },
        changes: &["epsilon.persistence", "epsilon.decay_s"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/07-safety.toml",
            toml: include_str!("../../../presets/ladder/07-safety.toml"),
        },
        changes: &["learn.safety_lookahead_s", "learn.safety_min_command"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/08-refits.toml",
            toml: include_str!("../../../presets/ladder/08-refits.toml"),
        },
        changes: &["gp.first_refit_returns", "gp.refit_longest_every_returns"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/09-action-length-scale.toml",
            toml: include_str!("../../../presets/ladder/09-action-length-scale.toml"),
        },
        changes: &["gp.max_length_scales"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/10-eviction.toml",
            toml: include_str!("../../../presets/ladder/10-eviction.toml"),
        },
        changes: &["gp.evict_among_oldest"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/11-trim.toml",
            toml: include_str!("../../../presets/ladder/11-trim.toml"),
        },
        changes: &["learn.target_trim_time_s"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/12-champion.toml",
            toml: include_str!("../../../presets/ladder/12-champion.toml"),
        },
        changes: &["learn.champion_window_s"],
    },
    LadderStep {
        preset: Preset {
            name: "presets/ladder/13-budget.toml",
            toml: include_str!("../../../presets/ladder/13-budget.toml"),
        },
        changes: &["gp.budget"],
    },
];

/// Every built-in preset by its short name (`preset:NAME` wherever a
/// config file goes, `blimp config --preset NAME`): the file's name
/// without its folder and `.toml`.
pub fn every() -> impl Iterator<Item = (&'static str, Preset)> {
    std::iter::once(PAPER)
        .chain(BLIMPS)
        .map(|p| (p.short_name(), p))
}

/// The short names of [`every`] preset.
pub fn names() -> Vec<&'static str> {
    every().map(|(name, _)| name).collect()
}

/// The preset of short name `name`.
pub fn named(name: &str) -> Option<Preset> {
    every().find(|(n, _)| *n == name).map(|(_, p)| p)
}

/// One preset file, by its path in the repository.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Preset {
    /// Its path in the repository, which is also how reports name it.
    pub name: &'static str,
    /// Its text.
    pub toml: &'static str,
}

impl Preset {
    /// `paper` for `presets/paper.toml`.
    pub fn short_name(&self) -> &'static str {
        let file = self.name.rsplit('/').next().unwrap_or(self.name);
        file.strip_suffix(".toml").unwrap_or(file)
    }

    /// The preset over the defaults, validated.
    pub fn config(&self) -> Result<Config, ConfigError> {
        Config::from_toml_str(self.toml, self.name)
    }
}

/// `config` with the learner's sections (`[learn]`, `[gp]`, `[epsilon]`)
/// taken from `learner`: that learner on the same blimp and task.
pub fn with_learner_of(config: &Config, learner: &Config) -> Config {
    Config {
        learn: learner.learn.clone(),
        gp: learner.gp.clone(),
        epsilon: learner.epsilon.clone(),
        ..config.clone()
    }
}

/// The learner's sections (`"learn"`, `"gp"`, `"epsilon"`) that the
/// configuration file `config_toml` sets and in which its `config` differs
/// from `learner`: what [`with_learner_of`] drops of what the file asked for.
/// A file that does not parse sets nothing.
pub fn learner_sections_dropped(
    config_toml: &str,
    config: &Config,
    learner: &Config,
) -> Vec<&'static str> {
    let Ok(table) = config_toml.parse::<toml::Table>() else {
        return Vec::new();
    };
    [
        ("learn", config.learn != learner.learn),
        ("gp", config.gp != learner.gp),
        ("epsilon", config.epsilon != learner.epsilon),
    ]
    .into_iter()
    .filter_map(|(name, differs)| (differs && table.contains_key(name)).then_some(name))
    .collect()
}

/// `config` with the learner's sections at their defaults: the default
/// learner on the same blimp and task.
pub fn with_default_learner(config: &Config) -> Config {
    with_learner_of(config, &Config::default())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_preset_is_found_by_its_short_name_and_as_a_config_path() {
        assert_eq!(
            names(),
            ["paper", "large-heavy", "small-light", "leaky-payload"]
        );
        for (name, preset) in every() {
            let by_path = Config::load(std::path::Path::new(&format!("preset:{name}")))
                .expect("a built-in preset loads");
            assert_eq!(by_path, preset.config().expect("valid"), "{name}");
        }
        let unknown = Config::load(std::path::Path::new("preset:papr")).expect_err("no such");
        assert!(
            unknown.to_string().contains("paper, large-heavy"),
            "{unknown}"
        );
    }

    #[test]
    fn the_paper_preset_carries_the_papers_parameters() {
        let paper = PAPER.config().expect("the preset is valid");
        let l = &paper.learn;
        assert_eq!(l.control_period_s, 1.0, "Sec. VI: 1 s");
        assert_eq!(
            l.hold_decision_period_s, 1.0,
            "the paper flies its learned policy at its control period"
        );
        assert_eq!((l.gamma, l.theta), (0.8, 0.1), "Sec. V: theta 0.1");
        assert_eq!(l.bootstrap_s, 0.0, "Table I: Monte Carlo returns");
        assert_eq!(l.target_trim(), None, "the greedy action alone, no trim");
        // The paper's safety rule and nothing more.
        let rule = l.safety();
        assert_eq!(
            (rule.distance_m, rule.lookahead_s, rule.min_command),
            (1.5, 0.0, 0.0)
        );
        assert_eq!(paper.epsilon.persistence, 0.0, "plain epsilon-greedy");
        assert_eq!(
            paper.epsilon.decay_s, 100.0,
            "Fig. 4: epsilon falls over the 300 s"
        );
        assert_eq!(paper.gp.merge_distance, 0.01, "Sec. VI-A");
        assert!(
            !paper.gp.trend,
            "Sec. IV-B: the GP alone, no trend under it"
        );
        assert!(
            !paper.gp.previous_action,
            "Sec. V: the Q-function of (d, v, a), not of the previous command"
        );
        assert_eq!(
            paper.gp.prior_mean,
            blimp_learn::gp_q::PriorMean::Zero,
            "Sec. IV-B, eq. 6: q* = k* (K + sigma_n^2 I)^-1 q"
        );
        assert_eq!(
            paper.gp.evict_among_oldest, 1,
            "a sliding store: the least recently updated sample goes"
        );
        assert_eq!(
            (
                paper.gp.first_refit_returns,
                paper.gp.refit_every_returns,
                paper.gp.refit_longest_every_returns
            ),
            (100, 100, 100),
            "Sec. IV-B: after each round of 100 episodes"
        );
        // The blimp and the baselines are the defaults.
        let defaults = Config::default();
        assert_eq!(paper.sim, defaults.sim);
        assert_eq!(paper.pd2t2, defaults.pd2t2);
        assert_eq!(paper.dp, defaults.dp);
    }

    /// `section.field` of every learner field, with its value.
    fn learner_fields(config: &Config) -> std::collections::BTreeMap<String, serde_json::Value> {
        let mut fields = std::collections::BTreeMap::new();
        for (section, value) in [
            ("learn", serde_json::to_value(&config.learn)),
            ("gp", serde_json::to_value(&config.gp)),
            ("epsilon", serde_json::to_value(&config.epsilon)),
        ] {
            let Ok(serde_json::Value::Object(map)) = value else {
                panic!("{section} is a table");
            };
            for (key, v) in map {
                fields.insert(format!("{section}.{key}"), v);
            }
        }
        fields
    }

    #[test]
    fn each_ladder_step_changes_exactly_the_fields_it_names_and_the_last_is_the_default() {
        let mut before = PAPER.config().expect("the paper preset is valid");
        let mut before_name = PAPER.name;
        for step in LADDER {
            let config = step
                .preset
                .config()
                .unwrap_or_else(|e| panic!("{}: {e:?}", step.preset.name));
            assert_eq!(
                (
                    &config.sim,
                    &config.flight,
                    &config.pd2t2,
                    &config.dp,
                    &config.filter
                ),
                (
                    &before.sim,
                    &before.flight,
                    &before.pd2t2,
                    &before.dp,
                    &before.filter
                ),
                "{} changes the learner only",
                step.preset.name
            );
            let (was, now) = (learner_fields(&before), learner_fields(&config));
            let changed: Vec<&str> = now
                .iter()
                .filter(|(k, v)| was.get(*k) != Some(*v))
                .map(|(k, _)| k.as_str())
                .collect();
            let mut named = step.changes.to_vec();
            named.sort_unstable();
            assert_eq!(changed, named, "{} against {before_name}", step.preset.name);
            assert!(
                step.preset.toml.contains(&step.changes.join(", ")),
                "{} names its changes in its header",
                step.preset.name
            );
            assert!(!step.short_name().is_empty());
            before = config;
            before_name = step.preset.name;
        }
        let defaults = Config::default();
        assert_eq!(
            learner_fields(&before),
            learner_fields(&defaults),
            "the ladder ends at the default learner"
        );
    }

    #[test]
    fn every_variant_blimp_changes_only_the_blimp() {
        let defaults = Config::default();
        for preset in BLIMPS {
            let c = preset
                .config()
                .unwrap_or_else(|e| panic!("{}: {e:?}", preset.name));
            assert_ne!(c.sim, defaults.sim, "{} changes the blimp", preset.name);
            assert_eq!(with_default_learner(&c).learn, defaults.learn);
            assert_eq!(c.learn, defaults.learn, "{}", preset.name);
            assert_eq!(c.gp, defaults.gp, "{}", preset.name);
            assert_eq!(c.epsilon, defaults.epsilon, "{}", preset.name);
            assert_eq!(c.pd2t2, defaults.pd2t2, "{}", preset.name);
            assert_eq!(c.flight, defaults.flight, "{}", preset.name);
        }
    }

    #[test]
    fn the_dropped_learner_sections_are_the_ones_the_file_sets_differently() {
        let defaults = Config::default();
        let file = "[dp]\nd_step_m = 0.2\n[epsilon]\ndecay_s = 77.0\n";
        let config = Config::from_toml_str(file, "test").expect("valid");
        assert_eq!(
            learner_sections_dropped(file, &config, &defaults),
            ["epsilon"]
        );
        // Flown with its own learner, nothing is dropped.
        assert!(learner_sections_dropped(file, &config, &config).is_empty());
        // Sections the file does not set are not its to lose.
        let mut other = defaults.clone();
        other.gp.trend_ridge *= 2.0;
        assert_eq!(learner_sections_dropped(file, &config, &other), ["epsilon"]);
        // The paper preset sets all three, each unlike the default learner's.
        let paper = PAPER.config().expect("the preset is valid");
        assert_eq!(
            learner_sections_dropped(PAPER.toml, &paper, &defaults),
            ["learn", "gp", "epsilon"]
        );
        assert!(learner_sections_dropped(PAPER.toml, &paper, &paper).is_empty());
        assert!(learner_sections_dropped("not = [toml", &config, &defaults).is_empty());
    }
}
