//! The link failsafe every flight over a link obeys (`LinkFailsafe`): the
//! motors get the failsafe command whenever the link is down or no reading
//! has come yet. The pilot applies it to the learner; [`Guarded`] to a fixed
//! controller (PD^2-T_2, a learned model flown without learning, a constant
//! command), noting the changes as events like the pilot's.

use blimp_core::{
    Controller, ControllerError, Decision, EnvHealth, Event, EventKind, LinkDown, MotorCommand,
    StateEstimate,
};

/// The command sent while the link is silent and when a flight ends: motors
/// off, as the gondola's own failsafe (docs/protocol.md).
pub const FAILSAFE_COMMAND: MotorCommand = MotorCommand::ZERO;

/// A change of the link at a decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Change {
    /// It went down: the failsafe command from now on.
    Lost,
    /// It came back.
    Back,
}

/// What the link failsafe says at one decision.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Gate {
    /// What changed since the last decision, if anything.
    pub(crate) change: Option<Change>,
    /// Whether the controller may fly: the link is up and a reading has
    /// come; otherwise the failsafe command is held.
    pub(crate) fly: bool,
}

/// The link's last reported health, and whether the failsafe is held.
#[derive(Debug, Clone, Default)]
pub(crate) struct LinkFailsafe {
    health: Option<EnvHealth>,
    in_failsafe: bool,
}

impl LinkFailsafe {
    /// The flight loop's report, before the decision.
    pub(crate) fn observe(&mut self, health: &EnvHealth) {
        self.health = Some(health.clone());
    }

    /// The last report.
    pub(crate) fn health(&self) -> Option<&EnvHealth> {
        self.health.as_ref()
    }

    /// Whether the failsafe command is held now.
    pub(crate) fn in_failsafe(&self) -> bool {
        self.in_failsafe
    }

    /// Why the link counts as down, for events: readings stopped, or the
    /// vehicle says it is in its own failsafe (it does not apply commands).
    pub(crate) fn why_down(&self) -> LinkDown {
        if self.health.as_ref().is_some_and(|h| h.vehicle_failsafe) {
            LinkDown::VehicleFailsafe
        } else {
            LinkDown::Silent
        }
    }

    /// What may happen at a decision on `estimate`.
    pub(crate) fn gate(&mut self, estimate: &StateEstimate) -> Gate {
        let up = self.health.as_ref().is_none_or(|h| h.up);
        if !up {
            let change = (!self.in_failsafe).then_some(Change::Lost);
            self.in_failsafe = true;
            return Gate { change, fly: false };
        }
        let change = std::mem::take(&mut self.in_failsafe).then_some(Change::Back);
        Gate {
            change,
            fly: estimate.initialised,
        }
    }
}

/// `inner` behind the link failsafe.
pub struct Guarded {
    inner: Box<dyn Controller>,
    link: LinkFailsafe,
    events: Vec<Event>,
}

impl Guarded {
    /// Guard `inner`.
    pub fn new(inner: Box<dyn Controller>) -> Guarded {
        Guarded {
            inner,
            link: LinkFailsafe::default(),
            events: Vec::new(),
        }
    }

    /// Whether the failsafe command is held now.
    pub fn in_failsafe(&self) -> bool {
        self.link.in_failsafe()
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
        self.link.observe(health);
        self.inner.observe_env_health(health);
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let gate = self.link.gate(estimate);
        match gate.change {
            Some(Change::Lost) => self.events.push(Event {
                t_s: estimate.t_s,
                kind: EventKind::LinkLost {
                    cause: self.link.why_down(),
                    learning_paused: false,
                },
            }),
            Some(Change::Back) => self.events.push(Event {
                t_s: estimate.t_s,
                kind: EventKind::LinkBack { learning: false },
            }),
            None => {}
        }
        if !gate.fly {
            return Ok(FAILSAFE_COMMAND.value());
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

    fn events(&self) -> &[Event] {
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
            reading_age_s: 0.0,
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
            FAILSAFE_COMMAND.value(),
            "no reading yet"
        );
        assert_eq!(decide(&mut g, 0.1, true), 0.4);
        g.observe_env_health(&EnvHealth {
            up: false,
            ..EnvHealth::default()
        });
        assert_eq!(
            decide(&mut g, 0.2, true),
            FAILSAFE_COMMAND.value(),
            "link down"
        );
        assert!(g.in_failsafe());
        g.observe_env_health(&EnvHealth {
            up: true,
            ..EnvHealth::default()
        });
        assert_eq!(decide(&mut g, 0.3, true), 0.4, "link back");
        assert_eq!(g.events().len(), 2, "{:?}", g.events());
    }

    #[test]
    fn a_vehicle_in_its_own_failsafe_is_said_to_be() {
        let mut g = Guarded::new(Box::new(Constant::new(0.4)));
        assert_eq!(g.decide(&estimate(0.1, true), 2.0).expect("a command"), 0.4);
        g.observe_env_health(&EnvHealth {
            up: false,
            vehicle_failsafe: true,
            ..EnvHealth::default()
        });
        assert_eq!(
            g.decide(&estimate(0.2, true), 2.0).expect("a command"),
            FAILSAFE_COMMAND.value()
        );
        let said = &g.events()[0];
        assert!(
            matches!(
                said.kind,
                EventKind::LinkLost {
                    cause: LinkDown::VehicleFailsafe,
                    ..
                }
            ),
            "{said:?}"
        );
        assert!(said
            .kind
            .to_string()
            .contains("gondola is in its own failsafe"));
    }
}
