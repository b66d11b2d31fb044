//! Ending a flight early when asked (Ctrl-C, SIGTERM): a wrapper that marks
//! the environment's steps truncated once a flag is set, the way
//! Gymnasium's time limit truncates, so the one flight loop stops at the
//! next tick and the caller writes what the flight produced.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use blimp_core::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation, Step, TrueState,
};

/// `env`, truncated from the first step after `stop` is set.
pub struct Interruptible<E> {
    env: E,
    stop: Arc<AtomicBool>,
}

impl<E> Interruptible<E> {
    /// Wrap `env`.
    pub fn new(env: E, stop: Arc<AtomicBool>) -> Interruptible<E> {
        Interruptible { env, stop }
    }

    /// The wrapped environment.
    pub fn inner(&self) -> &E {
        &self.env
    }

    /// Whether the flight was asked to stop.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

impl<E: Env> Env for Interruptible<E> {
    fn spec(&self) -> EnvSpec {
        self.env.spec()
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        self.env.reset(seed)
    }

    fn health(&self) -> Option<EnvHealth> {
        self.env.health()
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        let mut step = self.env.step(command)?;
        step.truncated |= self.stopped();
        Ok(step)
    }
}

impl<E: GroundTruth> GroundTruth for Interruptible<E> {
    fn true_state(&self) -> Option<TrueState> {
        self.env.true_state()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blimp_sim::{SimConfig, SimEnv};

    #[test]
    fn steps_are_truncated_from_the_stop_on() {
        let stop = Arc::new(AtomicBool::new(false));
        let mut env = Interruptible::new(
            SimEnv::new(SimConfig::default()).expect("defaults"),
            Arc::clone(&stop),
        );
        env.reset(0).expect("reset");
        let (u, _) = MotorCommand::clamped(0.2);
        assert!(!env.step(u).expect("step").truncated);
        stop.store(true, Ordering::Relaxed);
        assert!(env.step(u).expect("step").truncated);
        assert!(env.true_state().is_some());
    }
}
