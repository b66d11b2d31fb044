//! The learner of a configuration: the one place a Monte Carlo learner is
//! built from a [`Config`] (its `[learn]`, `[epsilon]` and the Q-function's
//! section), for `blimp learn`, `blimp fly`, the experiments and Python.

use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{EpsilonSchedule, MonteCarloLearner, QFunction};
use blimp_learn::tabular::TabularQ;
use blimp_learn::LearnConfigError;

use crate::config::Config;

/// Why a configuration's learner cannot be built.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LearnerError {
    /// The GP Q-function cannot start from `[gp]`.
    #[error("the GP Q-function cannot be built")]
    Gp(#[from] blimp_gp::GpError),
    /// `[learn]` or `[epsilon]` cannot work.
    #[error("the learner's settings cannot work")]
    Settings(#[from] LearnConfigError),
}

impl Config {
    /// The GP Monte Carlo learner of this configuration, exploring with
    /// `seed`, its hyperparameters fitted in `fit_mode` (deterministic on
    /// the simulator, in the background on a real blimp).
    pub fn learner(
        &self,
        seed: u64,
        fit_mode: FitMode,
    ) -> Result<MonteCarloLearner<GpQ>, LearnerError> {
        let q = GpQ::new(self.gp.clone(), fit_mode, &self.learn)?;
        Ok(self.learner_over(q, seed)?)
    }

    /// The tabular Monte Carlo baseline of this configuration (`[tabular]`).
    pub fn tabular_learner(
        &self,
        seed: u64,
    ) -> Result<MonteCarloLearner<TabularQ>, LearnConfigError> {
        self.learner_over(TabularQ::new(self.tabular.clone()), seed)
    }

    /// The Monte Carlo learner of this configuration over the Q-function
    /// `q` (a GP with other settings than `[gp]`'s, say).
    pub fn learner_over<Q: QFunction>(
        &self,
        q: Q,
        seed: u64,
    ) -> Result<MonteCarloLearner<Q>, LearnConfigError> {
        MonteCarloLearner::new(q, self.learn.clone(), self.epsilon.clone(), seed)
    }
}

/// The frozen greedy policy of a learned model (`model.json` as
/// [`ModelFile::load`] reads it): its GP and `[learn]`, never exploring
/// (`epsilon` only fills the learner's schedule), never learning.
pub fn frozen(
    file: ModelFile,
    q: GpQ,
    epsilon: EpsilonSchedule,
) -> Result<MonteCarloLearner<GpQ>, LearnConfigError> {
    let mut learner = MonteCarloLearner::new(q, file.learn, epsilon, 0)?;
    learner.freeze();
    Ok(learner)
}
