//! The configuration presets of the repository's `presets/` folder, built
//! into the binary so that they work from any directory: the paper's own
//! learner, and the variant blimps no default was tuned for.

use crate::config::{Config, ConfigError};

/// The paper's learner (`presets/paper.toml`): 1 s, plain epsilon-greedy,
/// gamma 0.8, theta 0.1, merge distance 0.01, a refit every 100 returns, the
/// paper's safety rule.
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

/// One preset file, by its path in the repository.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Preset {
    /// Its path in the repository, which is also how reports name it.
    pub name: &'static str,
    /// Its text.
    pub toml: &'static str,
}

impl Preset {
    /// The preset over the defaults, validated.
    pub fn config(&self) -> Result<Config, ConfigError> {
        Config::from_toml_str(self.toml, self.name)
    }
}

/// `config` with the learner's sections (`[learn]`, `[gp]`, `[epsilon]`)
/// at their defaults: the default learner on the same blimp and task.
pub fn with_default_learner(config: &Config) -> Config {
    let defaults = Config::default();
    Config {
        learn: defaults.learn,
        gp: defaults.gp,
        epsilon: defaults.epsilon,
        ..config.clone()
    }
}
