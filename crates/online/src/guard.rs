//! A fixed controller over a link (PD^2-T_2, a learned model flown without
//! learning, a constant command): the pilot's failsafe without its learner.
//! Whenever the link is down, or no reading has come yet, the motors get the
//! failsafe command; the changes are noted as events, like the pilot's.

use blimp_core::{Controller, ControllerError, Decision, EnvHealth, StateEstimate};

use crate::pilot::FAILSAFE_COMMAND;

/// `inner` behind the link failsafe.
pub struct Guarded {
    inner: Box<dyn Controller>,
    health: Option<EnvHealth>,
    in_failsafe: bool,
    events: Vec<(f64, String)>,
}

impl Guarded {
    /// Guard `inner`.
    pub fn new(inner: Box<dyn Controller>) -> Guarded {
        Guarded {
            inner,
            health: None,
            in_failsafe: false,
            events: Vec::new(),
        }
    }

    /// Whether the failsafe command is held now.
    pub fn in_failsafe(&self) -> bool {
        self.in_failsafe
    }
}

impl Controller for Guarded {
    fn name(&self) -> String {
        format!("{} over a link", self.inner.name())
    }

    fn period_s(&self) -> f64 {
        self.inner.period_s()
    }

    fn observe_env_health(&mut self, health: &EnvHealth) {
        self.health = Some(health.clone());
        self.inner.observe_env_health(health);
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let t_s = estimate.t_s;
        let up = self.health.as_ref().is_none_or(|h| h.up);
        if !up {
            if !self.in_failsafe {
                self.in_failsafe = true;
                self.events
                    .push((t_s, "link lost: failsafe (motors off)".into()));
            }
            return Ok(FAILSAFE_COMMAND);
        }
        if self.in_failsafe {
            self.in_failsafe = false;
            self.events
                .push((t_s, "link back: controller resumed".into()));
        }
        if !estimate.initialised {
            return Ok(FAILSAFE_COMMAND);
        }
        self.inner.decide(estimate, target_m)
    }

    fn reset(&mut self) {
        self.inner.reset();
    }

    fn last_decision(&self) -> Option<Decision> {
        self.inner.last_decision()
    }

    fn greedy_action(&self, d_m: f64, v_mps: f64) -> Option<f64> {
        self.inner.greedy_action(d_m, v_mps)
    }

    fn events(&self) -> &[(f64, String)] {
        &self.events
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use blimp_control::Constant;

    fn estimate(t_s: f64, initialised: bool) -> StateEstimate {
        StateEstimate {
            t_s,
            height_m: 2.0,
            velocity_mps: 0.0,
            initialised,
        }
    }

    #[test]
    fn the_failsafe_holds_while_the_link_is_down_and_before_the_first_reading() {
        let mut g = Guarded::new(Box::new(Constant::new(0.4)));
        let decide = |g: &mut Guarded, t_s, initialised| {
            g.decide(&estimate(t_s, initialised), 2.0)
                .expect("a command")
        };
        assert_eq!(
            decide(&mut g, 0.0, false),
            FAILSAFE_COMMAND,
            "no reading yet"
        );
        assert_eq!(decide(&mut g, 0.1, true), 0.4);
        g.observe_env_health(&EnvHealth {
            up: false,
            ..EnvHealth::default()
        });
        assert_eq!(decide(&mut g, 0.2, true), FAILSAFE_COMMAND, "link down");
        assert!(g.in_failsafe());
        g.observe_env_health(&EnvHealth {
            up: true,
            ..EnvHealth::default()
        });
        assert_eq!(decide(&mut g, 0.3, true), 0.4, "link back");
        assert_eq!(g.events().len(), 2, "{:?}", g.events());
    }
}
