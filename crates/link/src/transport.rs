//! Byte carriers for the protocol's lines: UDP (the simulator server, boards
//! on Wi-Fi) and serial (a USB cable or radio modem to the gondola).

use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::Duration;

use crate::protocol::LineBuffer;

/// Why a link could not be opened or used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LinkError {
    /// The address is not `udp://HOST:PORT` or `serial://PATH[?baud=N]`.
    #[error("link address `{address}`: {reason}")]
    Address {
        /// What was given.
        address: String,
        /// What is wrong.
        reason: String,
    },
    /// The address names a host that does not resolve (a network or name
    /// service problem, or a typo in the name).
    #[error("link address `{address}`: {reason}")]
    Unresolved {
        /// What was given.
        address: String,
        /// What the resolver said.
        reason: String,
    },
    /// The operating system refused.
    #[error("link {address}")]
    Io {
        /// The link.
        address: String,
        /// The error.
        source: std::io::Error,
    },
    /// The serial port could not be opened.
    #[error("serial port {path}")]
    Serial {
        /// The device.
        path: String,
        /// What the driver said.
        #[source]
        source: serialport::Error,
    },
}

/// Where the gondola is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkAddress {
    /// UDP to this host and port.
    Udp(SocketAddr),
    /// A serial device at a baud rate (default 115200).
    Serial {
        /// Device path, such as /dev/ttyUSB0.
        path: String,
        /// Bits per second.
        baud: u32,
    },
}

impl std::str::FromStr for LinkAddress {
    type Err = LinkError;

    fn from_str(s: &str) -> Result<Self, LinkError> {
        let bad = |reason: &str| LinkError::Address {
            address: s.to_string(),
            reason: reason.to_string(),
        };
        let unresolved = |reason: String| LinkError::Unresolved {
            address: s.to_string(),
            reason,
        };
        if let Some(rest) = s.strip_prefix("udp://") {
            let addr = rest
                .to_socket_addrs()
                .map_err(|e| unresolved(format!("cannot resolve `{rest}`: {e}")))?
                .next()
                .ok_or_else(|| unresolved("the host resolves to no address".into()))?;
            Ok(LinkAddress::Udp(addr))
        } else if let Some(rest) = s.strip_prefix("serial://") {
            let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
            if path.is_empty() {
                return Err(bad("no device path (serial:///dev/ttyUSB0?baud=115200)"));
            }
            let mut baud = 115_200;
            for pair in query.split('&').filter(|p| !p.is_empty()) {
                match pair.split_once('=') {
                    Some(("baud", v)) => {
                        baud =
                            v.parse().ok().filter(|b| *b > 0).ok_or_else(|| {
                                bad(&format!("baud `{v}` is not a positive integer"))
                            })?;
                    }
                    _ => return Err(bad(&format!("unknown option `{pair}` (only baud=N)"))),
                }
            }
            Ok(LinkAddress::Serial {
                path: path.to_string(),
                baud,
            })
        } else {
            Err(bad(crate::EVERY_SCHEME))
        }
    }
}

impl std::fmt::Display for LinkAddress {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LinkAddress::Udp(a) => write!(f, "udp://{a}"),
            LinkAddress::Serial { path, baud } => write!(f, "serial://{path}?baud={baud}"),
        }
    }
}

/// Carries protocol lines to the gondola and back.
pub trait Transport: Send {
    /// Send one line (newline included).
    fn send(&mut self, line: &[u8]) -> std::io::Result<()>;

    /// Wait up to `timeout` for bytes and append the complete lines to `out`.
    /// Returning with nothing is not an error.
    fn receive(&mut self, timeout: Duration, out: &mut Vec<Vec<u8>>) -> std::io::Result<()>;

    /// Lines dropped for being too long.
    fn too_long(&self) -> u64;

    /// Sends or receives the operating system said nobody listens for (a
    /// UDP port that answered "port unreachable"): a gondola that is off,
    /// or a wrong port, told apart from one that hears but stays silent.
    fn refused(&self) -> u64 {
        0
    }
}

/// A socket's wait must be positive.
pub(crate) fn at_least_a_tick(timeout: Duration) -> Duration {
    timeout.max(Duration::from_micros(100))
}

pub(crate) fn quiet(kind: ErrorKind) -> bool {
    // Nothing arrived in time, or a signal interrupted the wait. And a peer
    // that is not (yet, or no longer) listening makes Linux report
    // ConnectionRefused on the next receive: for a link that is "nothing
    // arrived", which the supervisor notices by the silence.
    matches!(
        kind,
        ErrorKind::WouldBlock
            | ErrorKind::TimedOut
            | ErrorKind::ConnectionRefused
            | ErrorKind::Interrupted
    )
}

/// UDP: one or more lines per datagram.
pub struct UdpTransport {
    socket: UdpSocket,
    lines: LineBuffer,
    buffer: Vec<u8>,
    refused: u64,
}

impl UdpTransport {
    /// A socket on an ephemeral local port, connected to `peer`.
    pub fn connect(peer: SocketAddr) -> Result<UdpTransport, LinkError> {
        let io = |source| LinkError::Io {
            address: format!("udp://{peer}"),
            source,
        };
        let local: SocketAddr = if peer.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(local).map_err(io)?;
        socket.connect(peer).map_err(io)?;
        Ok(UdpTransport {
            socket,
            lines: LineBuffer::default(),
            buffer: vec![0; 2048],
            refused: 0,
        })
    }

    fn count_refusal(&mut self, e: &std::io::Error) {
        if e.kind() == ErrorKind::ConnectionRefused {
            self.refused = self.refused.saturating_add(1);
        }
    }
}

impl Transport for UdpTransport {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        match self.socket.send(line) {
            Ok(_) => Ok(()),
            Err(e) if quiet(e.kind()) => {
                self.count_refusal(&e);
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<Vec<u8>>) -> std::io::Result<()> {
        self.socket
            .set_read_timeout(Some(at_least_a_tick(timeout)))?;
        match self.socket.recv(&mut self.buffer) {
            Ok(n) => {
                self.lines.push_datagram(&self.buffer[..n], out);
                Ok(())
            }
            Err(e) if quiet(e.kind()) => {
                self.count_refusal(&e);
                Ok(())
            }
            Err(e) => Err(e),
        }
    }

    fn too_long(&self) -> u64 {
        self.lines.too_long
    }

    fn refused(&self) -> u64 {
        self.refused
    }
}

/// Serial: a byte stream split at newlines.
pub struct SerialTransport {
    port: Box<dyn serialport::SerialPort>,
    lines: LineBuffer,
    buffer: Vec<u8>,
}

impl SerialTransport {
    /// Open `path` at `baud` (8N1, no flow control).
    pub fn open(path: &str, baud: u32) -> Result<SerialTransport, LinkError> {
        let port = serialport::new(path, baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|source| LinkError::Serial {
                path: path.to_string(),
                source,
            })?;
        Ok(SerialTransport::from_port(port))
    }

    /// Wrap an open port (a pty in tests).
    pub fn from_port(port: Box<dyn serialport::SerialPort>) -> SerialTransport {
        SerialTransport {
            port,
            lines: LineBuffer::default(),
            buffer: vec![0; 1024],
        }
    }
}

impl Transport for SerialTransport {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        self.port.write_all(line)?;
        self.port.flush()
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<Vec<u8>>) -> std::io::Result<()> {
        self.port
            .set_timeout(at_least_a_tick(timeout))
            .map_err(std::io::Error::other)?;
        match self.port.read(&mut self.buffer) {
            Ok(n) => {
                self.lines.push(&self.buffer[..n], out);
                Ok(())
            }
            Err(e) if quiet(e.kind()) => Ok(()),
            Err(e) => Err(e),
        }
    }

    fn too_long(&self) -> u64 {
        self.lines.too_long
    }
}

/// Open the transport for `address`.
pub fn open(address: &LinkAddress) -> Result<Box<dyn Transport>, LinkError> {
    Ok(match address {
        LinkAddress::Udp(peer) => Box::new(UdpTransport::connect(*peer)?),
        LinkAddress::Serial { path, baud } => Box::new(SerialTransport::open(path, *baud)?),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_parse_or_say_what_is_wrong() {
        assert_eq!(
            "udp://127.0.0.1:9000".parse::<LinkAddress>().ok(),
            Some(LinkAddress::Udp(([127, 0, 0, 1], 9000).into()))
        );
        assert_eq!(
            "serial:///dev/ttyUSB0?baud=57600"
                .parse::<LinkAddress>()
                .ok(),
            Some(LinkAddress::Serial {
                path: "/dev/ttyUSB0".into(),
                baud: 57600
            })
        );
        assert_eq!(
            "serial:///dev/ttyACM0".parse::<LinkAddress>().ok(),
            Some(LinkAddress::Serial {
                path: "/dev/ttyACM0".into(),
                baud: 115_200
            })
        );
        for bad in [
            "tcp://x:1",
            "udp://nohostport",
            "serial://",
            "serial:///dev/x?baud=fast",
            "serial:///dev/x?parity=odd",
        ] {
            let e = bad.parse::<LinkAddress>().expect_err(bad);
            assert!(e.to_string().contains(bad), "{e}");
        }
    }

    #[test]
    fn udp_carries_lines_both_ways() {
        let server = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let mut client =
            UdpTransport::connect(server.local_addr().expect("addr")).expect("connect");
        client.send(b"$HB,0*56\n").expect("send");
        let mut buf = [0u8; 64];
        let (n, from) = server.recv_from(&mut buf).expect("recv");
        assert_eq!(&buf[..n], b"$HB,0*56\n");
        server.send_to(b"$A*00\n$B*00\n", from).expect("reply");
        let mut lines = Vec::new();
        client
            .receive(Duration::from_secs(2), &mut lines)
            .expect("receive");
        assert_eq!(lines, vec![b"$A*00\n".to_vec(), b"$B*00\n".to_vec()]);
    }

    #[test]
    fn serial_carries_lines_over_a_pty_pair() {
        let (a, b) = serialport::TTYPort::pair().expect("a pty pair");
        let mut left = SerialTransport::from_port(Box::new(a));
        let mut right = SerialTransport::from_port(Box::new(b));
        left.send(b"$HB,0*56\n$HB,").expect("send");
        left.send(b"1*57\n").expect("send");
        let mut lines = Vec::new();
        for _ in 0..20 {
            right
                .receive(Duration::from_millis(50), &mut lines)
                .expect("receive");
            if lines.len() == 2 {
                break;
            }
        }
        assert_eq!(lines, vec![b"$HB,0*56\n".to_vec(), b"$HB,1*57\n".to_vec()]);
    }
}
