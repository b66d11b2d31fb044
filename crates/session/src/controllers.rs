//! The controller registry: a name on the command line becomes a controller.
//!
//! To add a controller: implement [`blimp_core::Controller`] (in
//! `blimp-control` for classical ones), add a variant here, its parse rule
//! and its `build` arm.

use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::sync::Arc;

use blimp_baseline::dp::{DpController, DpError, DpKey, DpPolicy};
use blimp_baseline::mpc::{MpcController, MpcSettings};
use blimp_control::{Pd2T2, ThrustModel};
use blimp_core::Controller;
use blimp_learn::gp_q::{ModelError, ModelFile};

use crate::config::Config;

/// A controller named on the command line.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ControllerSpec {
    /// `constant:U`: always command `U`.
    Constant(f64),
    /// `pd2t2`: the PD^2-T_2 baseline with the configured gains.
    Pd2T2,
    /// `dp`: the DP policy for the configured simulator (cached).
    Dp,
    /// `dp-dv`: the same policy as a function of `(d, v)` alone, blind to
    /// its previous command as the learners are.
    DpDv,
    /// `model:PATH`: a learned GP policy saved by `blimp learn`, flown frozen.
    Model(std::path::PathBuf),
    /// `excite`: the excitation flight `blimp identify` fits a model to.
    Excite,
    /// `mpc`: model-predictive control on the configured simulator's plant,
    /// the limit hold ratios are shown against.
    Mpc,
}

/// What building a controller may need besides its name.
#[derive(Debug, Clone, Copy)]
pub struct BuildContext<'a> {
    /// The validated configuration.
    pub config: &'a Config,
    /// Where solved DP policies are cached.
    pub cache_dir: &'a Path,
}

/// The designer's thrust model of the configured motors (what PD^2-T_2's PWM knows).
pub fn thrust_model(config: &Config) -> ThrustModel {
    let m = &config.sim.motors;
    ThrustModel {
        dead_zone: m.dead_zone,
        full_thrust_n: f64::from(m.count) * m.max_thrust_per_motor_n,
        reverse_ratio: m.reverse_thrust_ratio,
    }
}

/// The limit controller on the configured simulator's plant, deciding at
/// the sensor's rate (as PD^2-T_2).
pub fn limit_controller(config: &Config) -> MpcController {
    MpcController::new(
        &config.sim,
        &config.filter,
        1.0 / config.sim.sensor.rate_hz,
        MpcSettings::default(),
    )
}

/// Where solved DP policies are cached where the user's cache folder is
/// unknown (no home folder), relative to the working folder.
pub const FALLBACK_CACHE_DIR: &str = "runs/cache";

/// Where solved DP policies are cached unless `--cache` says otherwise:
/// `$BLIMP_CACHE` if set, else blimp-rl's folder in the user's cache
/// (`$XDG_CACHE_HOME/blimp-rl` or `~/.cache/blimp-rl` on Linux,
/// `~/Library/Caches/blimp-rl` on macOS), shared by every working folder,
/// so that a solve (seconds) happens once per configuration per machine.
pub fn default_cache_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("BLIMP_CACHE").filter(|d| !d.is_empty()) {
        return PathBuf::from(dir);
    }
    directories::ProjectDirs::from("", "", "blimp-rl")
        .map(|dirs| dirs.cache_dir().to_path_buf())
        .unwrap_or_else(|| PathBuf::from(FALLBACK_CACHE_DIR))
}

/// The DP policy for a configuration, from the cache or solved.
pub fn dp_policy(config: &Config, cache_dir: &Path) -> Result<DpPolicy, DpError> {
    let key = DpKey::new(
        config.sim.clone(),
        config.flight.target_m,
        config.learn.clone(),
        config.dp.clone(),
    );
    DpPolicy::load_or_solve(key, cache_dir)
}

/// A controller name that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerSpecError {
    /// Unknown controller name.
    #[error("unknown controller `{0}`; known: constant:U (U a command in [-0.8, 0.8]), pd2t2, dp, dp-dv, mpc, model:PATH, excite")]
    Unknown(String),
    /// The parameter of a controller is not a number.
    #[error("controller `{spec}`: `{parameter}` is not a number; write e.g. constant:0.3")]
    NotANumber {
        /// The whole spec as given.
        spec: String,
        /// The parameter.
        parameter: String,
    },
    /// The parameter of a controller is not a motor command.
    #[error("controller `{spec}`")]
    BadCommand {
        /// The whole spec as given.
        spec: String,
        /// What is wrong with it.
        #[source]
        source: blimp_core::CommandError,
    },
}

/// A controller that parsed but could not be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerBuildError {
    /// The DP policy could not be solved or loaded.
    #[error("cannot build controller `dp`")]
    Dp(#[from] DpError),
    /// The learned model could not be loaded.
    #[error("cannot build controller `model:{}`", path.display())]
    Model {
        /// The model file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: ModelError,
    },
    /// The model's learning settings cannot fly.
    #[error("cannot build controller `model:{}`", path.display())]
    Learner {
        /// The model file.
        path: std::path::PathBuf,
        /// Why.
        #[source]
        source: blimp_learn::LearnConfigError,
    },
}

impl FromStr for ControllerSpec {
    type Err = ControllerSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, parameter) = s.split_once(':').unwrap_or((s, ""));
        match name {
            "constant" => {
                let u: f64 = parameter
                    .parse()
                    .map_err(|_| ControllerSpecError::NotANumber {
                        spec: s.to_owned(),
                        parameter: parameter.to_owned(),
                    })?;
                blimp_core::MotorCommand::new(u).map_err(|source| {
                    ControllerSpecError::BadCommand {
                        spec: s.to_owned(),
                        source,
                    }
                })?;
                Ok(ControllerSpec::Constant(u))
            }
            "pd2t2" if parameter.is_empty() => Ok(ControllerSpec::Pd2T2),
            "dp" if parameter.is_empty() => Ok(ControllerSpec::Dp),
            "dp-dv" if parameter.is_empty() => Ok(ControllerSpec::DpDv),
            "excite" if parameter.is_empty() => Ok(ControllerSpec::Excite),
            "mpc" if parameter.is_empty() => Ok(ControllerSpec::Mpc),
            "model" if !parameter.is_empty() => Ok(ControllerSpec::Model(parameter.into())),
            _ => Err(ControllerSpecError::Unknown(s.to_owned())),
        }
    }
}

impl ControllerSpec {
    /// Build the controller.
    pub fn build(
        &self,
        context: BuildContext<'_>,
    ) -> Result<Box<dyn Controller>, ControllerBuildError> {
        let config = context.config;
        match self {
            ControllerSpec::Constant(u) => Ok(Box::new(blimp_control::Constant::new(*u))),
            ControllerSpec::Excite => Ok(Box::new(blimp_control::Excite::new(
                1.0 / config.sim.sensor.rate_hz,
            ))),
            ControllerSpec::Pd2T2 => Ok(Box::new(Pd2T2::new(
                config.pd2t2,
                thrust_model(config),
                1.0 / config.sim.sensor.rate_hz,
            ))),
            ControllerSpec::Mpc => Ok(Box::new(limit_controller(config))),
            ControllerSpec::Dp => Ok(Box::new(DpController::new(Arc::new(dp_policy(
                config,
                context.cache_dir,
            )?)))),
            ControllerSpec::DpDv => Ok(Box::new(DpController::of_d_and_v(Arc::new(dp_policy(
                config,
                context.cache_dir,
            )?)))),
            ControllerSpec::Model(path) => {
                let (file, q) =
                    ModelFile::load(path).map_err(|source| ControllerBuildError::Model {
                        path: path.clone(),
                        source,
                    })?;
                let learner =
                    crate::learner::frozen(file, q, config.epsilon.clone()).map_err(|source| {
                        ControllerBuildError::Learner {
                            path: path.clone(),
                            source,
                        }
                    })?;
                Ok(Box::new(learner))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_constant_and_rejects_nonsense() {
        assert_eq!("constant:0.3".parse(), Ok(ControllerSpec::Constant(0.3)));
        assert!(matches!(
            "constant:x".parse::<ControllerSpec>(),
            Err(ControllerSpecError::NotANumber { .. })
        ));
        assert!(matches!(
            "constant:0.9".parse::<ControllerSpec>(),
            Err(ControllerSpecError::BadCommand { .. })
        ));
        assert_eq!("pd2t2".parse(), Ok(ControllerSpec::Pd2T2));
        assert_eq!("dp".parse(), Ok(ControllerSpec::Dp));
        assert_eq!("dp-dv".parse(), Ok(ControllerSpec::DpDv));
        assert_eq!("excite".parse(), Ok(ControllerSpec::Excite));
        assert_eq!("mpc".parse(), Ok(ControllerSpec::Mpc));
        assert!(matches!(
            "warp".parse::<ControllerSpec>(),
            Err(ControllerSpecError::Unknown(_))
        ));
    }
}
