//! Where a MAVLink vehicle is and how blimp-rl speaks to it:
//! `mavlink+udp://HOST:PORT` (send to a vehicle that listens),
//! `mavlink+udpin://HOST:PORT` (listen; the vehicle sends first) and
//! `mavlink+serial://PATH?baud=N`, each with options after `?` (see
//! [`MavOptions`] and docs/mavlink.md).

use std::net::{SocketAddr, ToSocketAddrs};

use crate::transport::LinkError;

/// The scheme prefix every MAVLink link address starts with.
pub const SCHEME_PREFIX: &str = "mavlink+";

/// The carrier of a MAVLink link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MavCarrier {
    /// UDP to a vehicle (or router) listening at this address.
    Udp(SocketAddr),
    /// UDP listening at this address; replies go to whoever sent last.
    UdpIn(SocketAddr),
    /// A serial device (a telemetry radio, a USB cable to the board).
    Serial {
        /// Device path, such as /dev/ttyACM0.
        path: String,
        /// Bits per second.
        baud: u32,
    },
}

/// How blimp-rl appears on the MAVLink network and drives the vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct MavOptions {
    /// Our system id (`sysid=`). 255 by default: ArduPilot accepts
    /// RC_CHANNELS_OVERRIDE only from the system in its `MAV_GCS_SYSID`
    /// (`SYSID_MYGCS` before 4.7), whose default is 255.
    pub system_id: u8,
    /// Our component id (`compid=`). 191, MAV_COMP_ID_ONBOARD_COMPUTER:
    /// a companion computer, distinct from a ground station on system 255
    /// (MAVProxy's component is 0, Mission Planner's 190).
    pub component_id: u8,
    /// The vehicle's system id (`target=`); `None`: the first vehicle heard.
    pub target_system: Option<u8>,
    /// The RC channel the vertical command overrides (`channel=`, 1-8).
    /// 3: ArduPilot's `RCMAP_THROTTLE` default, which Blimp reads as up/down.
    pub throttle_channel: u8,
    /// DISTANCE_SENSOR readings per second the flight is planned for
    /// (`rate=`): one flight tick per reading. 10 Hz: the paper's sensor.
    pub sensor_rate_hz: f64,
    /// PWM of a centred stick, microseconds (`trim=`): ArduPilot's
    /// `RCx_TRIM` default 1500.
    pub trim_us: u16,
    /// PWM from centre to full stick, microseconds (`range=`): ArduPilot's
    /// `RCx_MIN`/`RCx_MAX` defaults 1100/1900 put full stick 400 us from trim.
    pub half_range_us: u16,
}

impl Default for MavOptions {
    fn default() -> Self {
        MavOptions {
            system_id: 255,
            component_id: 191,
            target_system: None,
            throttle_channel: 3,
            sensor_rate_hz: 10.0,
            trim_us: 1500,
            half_range_us: 400,
        }
    }
}

impl MavOptions {
    /// The PWM that asks for `command` (in [-0.8, 0.8], positive up): the
    /// stick's deflection from centre as a fraction of full stick, which is
    /// what Blimp's manual mode passes to the motors as the fraction of
    /// full thrust. 0.8 is 1820 us at the defaults, -0.8 1180 us.
    pub fn pwm_of(&self, command: f64) -> u16 {
        let pwm = f64::from(self.trim_us) + command * f64::from(self.half_range_us);
        // Inside (0, 65535): 0 would release the channel, 65535 leave it be.
        pwm.round().clamp(1.0, 65534.0) as u16
    }

    /// The command a PWM asks for (the inverse of [`MavOptions::pwm_of`]).
    pub fn command_of(&self, pwm: u16) -> f64 {
        (f64::from(pwm) - f64::from(self.trim_us)) / f64::from(self.half_range_us)
    }
}

/// A MAVLink link address with its options.
#[derive(Debug, Clone, PartialEq)]
pub struct MavAddress {
    /// Where.
    pub carrier: MavCarrier,
    /// How.
    pub options: MavOptions,
}

impl MavAddress {
    /// Whether `text` names a MAVLink link (rather than the text protocol's).
    pub fn is_mavlink(text: &str) -> bool {
        text.starts_with(SCHEME_PREFIX)
    }
}

fn resolve(text: &str, address: &str) -> Result<SocketAddr, LinkError> {
    let unresolved = |reason: String| LinkError::Unresolved {
        address: address.to_string(),
        reason,
    };
    text.to_socket_addrs()
        .map_err(|e| unresolved(format!("cannot resolve `{text}`: {e}")))?
        .next()
        .ok_or_else(|| unresolved("the host resolves to no address".into()))
}

fn number<T: std::str::FromStr>(
    key: &str,
    value: &str,
    what: &str,
    ok: impl Fn(&T) -> bool,
    bad: &dyn Fn(&str) -> LinkError,
) -> Result<T, LinkError> {
    value
        .parse::<T>()
        .ok()
        .filter(|v| ok(v))
        .ok_or_else(|| bad(&format!("{key} `{value}` must be {what}")))
}

impl std::str::FromStr for MavAddress {
    type Err = LinkError;

    fn from_str(s: &str) -> Result<Self, LinkError> {
        let bad = |reason: &str| LinkError::Address {
            address: s.to_string(),
            reason: reason.to_string(),
        };
        let rest = s.strip_prefix(SCHEME_PREFIX).ok_or_else(|| {
            bad("a MAVLink link starts with mavlink+udp://, mavlink+udpin:// or mavlink+serial://")
        })?;
        let (scheme, rest) = rest
            .split_once("://")
            .ok_or_else(|| bad(crate::EVERY_SCHEME))?;
        let (place, query) = rest.split_once('?').unwrap_or((rest, ""));
        let mut options = MavOptions::default();
        let mut baud = None;
        for pair in query.split('&').filter(|p| !p.is_empty()) {
            let (key, value) = pair
                .split_once('=')
                .ok_or_else(|| bad(&format!("option `{pair}` is not KEY=VALUE")))?;
            match key {
                "sysid" => {
                    options.system_id = number(key, value, "in 1-255", |v| *v >= 1, &bad)?;
                }
                "compid" => {
                    // 1 is MAV_COMP_ID_AUTOPILOT1: a flight controller's own
                    // component, whose frames would be taken for our echo.
                    options.component_id = number(
                        key,
                        value,
                        "in 2-255 (1 is a flight controller's autopilot)",
                        |v| *v >= 2,
                        &bad,
                    )?;
                }
                "target" => {
                    options.target_system =
                        Some(number(key, value, "in 1-255", |v| *v >= 1, &bad)?);
                }
                "channel" => {
                    options.throttle_channel = number(
                        key,
                        value,
                        "an RC channel 1-8",
                        |v| (1..=8).contains(v),
                        &bad,
                    )?;
                }
                "rate" => {
                    options.sensor_rate_hz = number(
                        key,
                        value,
                        "readings per second in [1, 100]",
                        |v: &f64| (1.0..=100.0).contains(v),
                        &bad,
                    )?;
                }
                "trim" => {
                    options.trim_us = number(
                        key,
                        value,
                        "microseconds in 800-2200",
                        |v| (800..=2200).contains(v),
                        &bad,
                    )?;
                }
                "range" => {
                    options.half_range_us = number(
                        key,
                        value,
                        "microseconds in 100-1000",
                        |v| (100..=1000).contains(v),
                        &bad,
                    )?;
                }
                "baud" if scheme == "serial" => {
                    baud = Some(number(key, value, "a positive integer", |v| *v > 0, &bad)?);
                }
                _ => {
                    return Err(bad(&format!(
                    "unknown option `{key}` (sysid, compid, target, channel, rate, trim, range{})",
                    if scheme == "serial" { ", baud" } else { "" }
                )))
                }
            }
        }
        let carrier = match scheme {
            "udp" => MavCarrier::Udp(resolve(place, s)?),
            "udpin" => MavCarrier::UdpIn(resolve(place, s)?),
            "serial" => {
                if place.is_empty() {
                    return Err(bad(
                        "no device path (mavlink+serial:///dev/ttyACM0?baud=115200)",
                    ));
                }
                MavCarrier::Serial {
                    path: place.to_string(),
                    baud: baud.unwrap_or(115_200),
                }
            }
            other => {
                return Err(bad(&format!(
                    "unknown carrier `{other}` (udp, udpin or serial)"
                )))
            }
        };
        Ok(MavAddress { carrier, options })
    }
}

impl std::fmt::Display for MavAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.carrier {
            MavCarrier::Udp(a) => write!(f, "mavlink+udp://{a}"),
            MavCarrier::UdpIn(a) => write!(f, "mavlink+udpin://{a}"),
            MavCarrier::Serial { path, baud } => write!(f, "mavlink+serial://{path}?baud={baud}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_with_their_options_or_say_what_is_wrong() {
        let a: MavAddress = "mavlink+udp://127.0.0.1:14550".parse().expect("udp");
        assert_eq!(a.carrier, MavCarrier::Udp(([127, 0, 0, 1], 14550).into()));
        assert_eq!(a.options, MavOptions::default());
        let a: MavAddress = "mavlink+udpin://0.0.0.0:14551?target=3&channel=4&rate=20"
            .parse()
            .expect("udpin");
        assert_eq!(a.carrier, MavCarrier::UdpIn(([0, 0, 0, 0], 14551).into()));
        assert_eq!(a.options.target_system, Some(3));
        assert_eq!(a.options.throttle_channel, 4);
        assert_eq!(a.options.sensor_rate_hz, 20.0);
        let a: MavAddress = "mavlink+serial:///dev/ttyACM0?baud=57600&sysid=250"
            .parse()
            .expect("serial");
        assert_eq!(
            a.carrier,
            MavCarrier::Serial {
                path: "/dev/ttyACM0".into(),
                baud: 57600
            }
        );
        assert_eq!(a.options.system_id, 250);
        assert_eq!(a.to_string(), "mavlink+serial:///dev/ttyACM0?baud=57600");
        for bad in [
            "mavlink+tcp://x:1",
            "mavlink+udp://nohostport",
            "mavlink+serial://",
            "mavlink+udp://127.0.0.1:1?channel=9",
            "mavlink+udp://127.0.0.1:1?rate=0",
            "mavlink+udp://127.0.0.1:1?sysid=0",
            "mavlink+udp://127.0.0.1:1?baud=9600",
            "mavlink+udp://127.0.0.1:1?colour",
            "mavlink+udp://127.0.0.1:1?compid=0",
            "mavlink+udp://127.0.0.1:1?compid=1",
            "mavlink:udp",
        ] {
            let e = bad.parse::<MavAddress>().expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    #[test]
    fn commands_map_to_pwm_and_back() {
        let o = MavOptions::default();
        assert_eq!(o.pwm_of(0.0), 1500);
        assert_eq!(o.pwm_of(0.8), 1820);
        assert_eq!(o.pwm_of(-0.8), 1180);
        for u in [-0.8, -0.3, 0.0, 0.25, 0.8] {
            assert!((o.command_of(o.pwm_of(u)) - u).abs() <= 0.5 / 400.0);
        }
    }
}
