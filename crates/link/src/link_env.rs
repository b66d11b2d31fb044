//! Either link behind one [`Env`]: the text protocol's gondola or a MAVLink
//! vehicle, chosen by the address (`mavlink+...` or not), so `blimp fly`
//! opens, flies and stops both the same way.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_core::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation, Step, TrueState,
};

use crate::auth::LinkKey;
use crate::gondola::GondolaEnv;
use crate::mav::{GroundStation, MavAddress, MavlinkEnv};
use crate::state::{LinkConfig, LinkHealth};
use crate::transport::{LinkAddress, LinkError};

/// Where the blimp is: a gondola's address or a MAVLink vehicle's.
#[derive(Debug, Clone, PartialEq)]
pub enum AnyAddress {
    /// The text protocol (docs/protocol.md).
    Text(LinkAddress),
    /// MAVLink 2 (docs/mavlink.md).
    Mavlink(MavAddress),
}

impl std::str::FromStr for AnyAddress {
    type Err = LinkError;

    fn from_str(s: &str) -> Result<Self, LinkError> {
        if MavAddress::is_mavlink(s) {
            s.parse().map(AnyAddress::Mavlink)
        } else {
            s.parse().map(AnyAddress::Text)
        }
    }
}

impl std::fmt::Display for AnyAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AnyAddress::Text(a) => a.fmt(f),
            AnyAddress::Mavlink(a) => a.fmt(f),
        }
    }
}

/// The blimp at the other end of a link.
pub enum LinkEnv {
    /// A gondola speaking the text protocol.
    Gondola(GondolaEnv),
    /// A MAVLink flight controller.
    Mavlink(MavlinkEnv),
}

impl LinkEnv {
    /// Open the link at `address`: `key` authenticates (text protocol v2)
    /// or signs (MAVLink 2); `None` is `--insecure`.
    pub fn open(
        address: &AnyAddress,
        config: LinkConfig,
        key: Option<LinkKey>,
        stop: Arc<AtomicBool>,
    ) -> Result<LinkEnv, LinkEnvError> {
        Ok(match address {
            AnyAddress::Text(a) => {
                let transport = crate::transport::open(a)?;
                LinkEnv::Gondola(GondolaEnv::new(transport, config, key, stop)?)
            }
            AnyAddress::Mavlink(a) => {
                let port = crate::mav::port::open(&a.carrier)?;
                LinkEnv::Mavlink(MavlinkEnv::new(port, a, config, key, stop)?)
            }
        })
    }

    /// Stop commanding the blimp, whatever ended the flight: the gondola
    /// gets the failsafe command; a MAVLink vehicle gets its override
    /// released (its own RC input and failsafe take over) and a STATUSTEXT
    /// saying why (`why`: "stopped", "failed", ...).
    pub fn stop_commanding(&mut self, failsafe: MotorCommand, why: &str) -> Result<(), EnvError> {
        match self {
            LinkEnv::Gondola(g) => g.send_command(failsafe),
            LinkEnv::Mavlink(m) => m.release(why),
        }
    }

    /// The link's health in full.
    pub fn link_health(&self) -> &LinkHealth {
        match self {
            LinkEnv::Gondola(g) => g.link_health(),
            LinkEnv::Mavlink(m) => m.link_health(),
        }
    }

    /// Where the learner's reports for a ground station go (MAVLink only).
    pub fn ground_station(&self) -> Option<GroundStation> {
        match self {
            LinkEnv::Gondola(_) => None,
            LinkEnv::Mavlink(m) => Some(m.ground_station()),
        }
    }

    fn inner(&self) -> &dyn Env {
        match self {
            LinkEnv::Gondola(g) => g,
            LinkEnv::Mavlink(m) => m,
        }
    }

    fn inner_mut(&mut self) -> &mut dyn Env {
        match self {
            LinkEnv::Gondola(g) => g,
            LinkEnv::Mavlink(m) => m,
        }
    }
}

/// Why a link could not be opened.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkEnvError {
    /// The carrier could not be opened.
    #[error(transparent)]
    Carrier(#[from] LinkError),
    /// The settings cannot work.
    #[error(transparent)]
    Settings(#[from] EnvError),
}

impl Env for LinkEnv {
    fn spec(&self) -> EnvSpec {
        self.inner().spec()
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        self.inner_mut().reset(seed)
    }

    fn health(&self) -> Option<EnvHealth> {
        self.inner().health()
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        self.inner_mut().step(command)
    }
}

impl GroundTruth for LinkEnv {
    /// A real blimp does not know its true state.
    fn true_state(&self) -> Option<TrueState> {
        None
    }
}
