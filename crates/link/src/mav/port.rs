//! Byte carriers for MAVLink frames: UDP out (to a listening vehicle), UDP
//! in (listening; replies go to the last sender whose frames passed the
//! checks) and serial.

use std::io::{Read, Write};
use std::net::{SocketAddr, UdpSocket};
use std::time::Duration;

use super::address::MavCarrier;
use super::frames::{Frame, FrameReader, MAX_FRAME};
use crate::transport::{at_least_a_tick, quiet, LinkError};

/// Carries frames to the vehicle and back.
pub trait MavPort: Send {
    /// Send one frame. With nobody to send to yet (UDP in, before the
    /// vehicle spoke) it is dropped: MAVLink resends everything it needs.
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()>;

    /// Wait up to `timeout` for bytes and append the frames they complete
    /// to `out`. Returning with nothing is not an error.
    fn receive(
        &mut self,
        timeout: Duration,
        reader: &mut FrameReader,
        out: &mut Vec<Frame>,
    ) -> std::io::Result<()>;

    /// From now on answer only `system` (the vehicle, once chosen): a
    /// listening port then follows its address alone.
    fn follow(&mut self, _system: u8) {}
}

/// A UDP datagram holds whole frames; 2 KiB holds several of the largest.
const DATAGRAM_BYTES: usize = 2048;

/// UDP, to one peer (`mavlink+udp://`: a connected socket, so the system
/// drops anyone else's datagrams) or listening (`mavlink+udpin://`).
struct Udp {
    socket: UdpSocket,
    /// Listening: replies go to the last sender whose frames passed (of
    /// the followed system, once there is one).
    listening: bool,
    peer: Option<SocketAddr>,
    following: Option<u8>,
    buffer: Vec<u8>,
}

impl MavPort for Udp {
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        let sent = match (self.listening, self.peer) {
            (false, _) => self.socket.send(frame),
            (true, Some(peer)) => self.socket.send_to(frame, peer),
            (true, None) => return Ok(()),
        };
        match sent {
            Err(e) if !quiet(e.kind()) => Err(e),
            _ => Ok(()),
        }
    }

    fn receive(
        &mut self,
        timeout: Duration,
        reader: &mut FrameReader,
        out: &mut Vec<Frame>,
    ) -> std::io::Result<()> {
        self.socket
            .set_read_timeout(Some(at_least_a_tick(timeout)))?;
        match self.socket.recv_from(&mut self.buffer) {
            Ok((n, from)) => {
                let before = out.len();
                reader.push_datagram(&self.buffer[..n], out);
                // Only a sender whose frames passed (signed ones, with a
                // key), of the vehicle once it is known, is answered: noise
                // or another system cannot turn the replies away.
                let answerable = out[before..].iter().any(|f| {
                    self.following
                        .is_none_or(|system| f.header.system_id == u32::from(system))
                });
                if self.listening && answerable {
                    self.peer = Some(from);
                }
                Ok(())
            }
            Err(e) if quiet(e.kind()) => Ok(()),
            Err(e) => Err(e),
        }
    }

    fn follow(&mut self, system: u8) {
        self.following = Some(system);
    }
}

/// A serial line: a byte stream.
struct Serial {
    port: Box<dyn serialport::SerialPort>,
    buffer: Vec<u8>,
}

impl MavPort for Serial {
    fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
        self.port.write_all(frame)?;
        self.port.flush()
    }

    fn receive(
        &mut self,
        timeout: Duration,
        reader: &mut FrameReader,
        out: &mut Vec<Frame>,
    ) -> std::io::Result<()> {
        self.port
            .set_timeout(at_least_a_tick(timeout))
            .map_err(std::io::Error::other)?;
        match self.port.read(&mut self.buffer) {
            Ok(n) => {
                reader.push(&self.buffer[..n], out);
                Ok(())
            }
            Err(e) if quiet(e.kind()) => Ok(()),
            Err(e) => Err(e),
        }
    }
}

/// Open the carrier.
pub fn open(carrier: &MavCarrier) -> Result<Box<dyn MavPort>, LinkError> {
    let io = |address: String| move |source| LinkError::Io { address, source };
    Ok(match carrier {
        MavCarrier::Udp(peer) => {
            let local: SocketAddr = if peer.is_ipv4() {
                ([0, 0, 0, 0], 0).into()
            } else {
                (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
            };
            let name = format!("mavlink+udp://{peer}");
            let socket = UdpSocket::bind(local).map_err(io(name.clone()))?;
            socket.connect(peer).map_err(io(name))?;
            Box::new(Udp {
                socket,
                listening: false,
                peer: Some(*peer),
                following: None,
                buffer: vec![0; DATAGRAM_BYTES],
            })
        }
        MavCarrier::UdpIn(listen) => {
            let socket =
                UdpSocket::bind(listen).map_err(io(format!("mavlink+udpin://{listen}")))?;
            Box::new(Udp {
                socket,
                listening: true,
                peer: None,
                following: None,
                buffer: vec![0; DATAGRAM_BYTES],
            })
        }
        MavCarrier::Serial { path, baud } => {
            let port = serialport::new(path, *baud)
                .timeout(Duration::from_millis(10))
                .open()
                .map_err(|source| LinkError::Serial {
                    path: path.clone(),
                    source,
                })?;
            Box::new(Serial {
                port,
                buffer: vec![0; MAX_FRAME],
            })
        }
    })
}

/// A serial port already open (a pty in tests).
pub fn from_serial_port(port: Box<dyn serialport::SerialPort>) -> Box<dyn MavPort> {
    Box::new(Serial {
        port,
        buffer: vec![0; MAX_FRAME],
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mav::dialect::{MavMessage, RANGEFINDER_DATA};
    use crate::mav::FrameWriter;

    /// A RANGEFINDER frame from `system`, unsigned.
    fn rangefinder(system: u8, metres: f32) -> Vec<u8> {
        FrameWriter::new(system, 1, None).encode(&MavMessage::RANGEFINDER(RANGEFINDER_DATA {
            distance: metres,
            voltage: 0.0,
        }))
    }

    #[test]
    fn serial_carries_frames_over_a_pty_pair() {
        let (a, b) = serialport::TTYPort::pair().expect("a pty pair");
        let mut left = from_serial_port(Box::new(a));
        let mut right = from_serial_port(Box::new(b));
        let mut writer = FrameWriter::new(1, 1, None);
        for metres in [1.0, 2.0, 3.0] {
            let frame = writer.encode(&MavMessage::RANGEFINDER(RANGEFINDER_DATA {
                distance: metres,
                voltage: 0.0,
            }));
            // Split mid-frame, as a serial line may deliver it.
            left.send(&frame[..5]).expect("send");
            left.send(&frame[5..]).expect("send");
        }
        let mut reader = FrameReader::new(None);
        let mut frames = Vec::new();
        for _ in 0..50 {
            right
                .receive(Duration::from_millis(20), &mut reader, &mut frames)
                .expect("receive");
            if frames.len() == 3 {
                break;
            }
        }
        let distances: Vec<f32> = frames
            .iter()
            .filter_map(|f| match &f.message {
                MavMessage::RANGEFINDER(r) => Some(r.distance),
                _ => None,
            })
            .collect();
        assert_eq!(distances, [1.0, 2.0, 3.0]);
    }

    #[test]
    fn udp_in_answers_only_a_sender_whose_frames_passed() {
        let free = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let listen = free.local_addr().expect("addr");
        drop(free);
        let mut port = open(&MavCarrier::UdpIn(listen)).expect("bind the freed port");
        let stranger = UdpSocket::bind("127.0.0.1:0").expect("bind");
        let vehicle = UdpSocket::bind("127.0.0.1:0").expect("bind");
        for s in [&stranger, &vehicle] {
            s.set_read_timeout(Some(Duration::from_millis(200)))
                .expect("timeout");
        }
        let mut reader = FrameReader::new(None);
        let mut frames = Vec::new();
        let mut buf = [0u8; 512];
        stranger.send_to(b"\xfd\x01noise", listen).expect("send");
        port.receive(Duration::from_secs(1), &mut reader, &mut frames)
            .expect("receive");
        assert!(frames.is_empty());
        port.send(b"to nobody yet").expect("send");
        assert!(stranger.recv(&mut buf).is_err(), "noise earned no reply");
        let frame = rangefinder(1, 1.0);
        vehicle.send_to(&frame, listen).expect("send");
        port.receive(Duration::from_secs(1), &mut reader, &mut frames)
            .expect("receive");
        assert_eq!(frames.len(), 1);
        stranger.send_to(b"\xfd\x01noise", listen).expect("send");
        port.receive(Duration::from_secs(1), &mut reader, &mut frames)
            .expect("receive");
        port.send(b"reply").expect("send");
        assert_eq!(
            vehicle.recv(&mut buf).ok(),
            Some(5),
            "the vehicle is answered"
        );
        assert!(stranger.recv(&mut buf).is_err());
        // Once the vehicle (system 1) is followed, valid frames of another
        // system do not take the replies either.
        port.follow(1);
        let other = rangefinder(9, 2.0);
        stranger.send_to(&other, listen).expect("send");
        port.receive(Duration::from_secs(1), &mut reader, &mut frames)
            .expect("receive");
        assert_eq!(frames.len(), 2, "the frame passes the checks");
        port.send(b"again").expect("send");
        assert_eq!(vehicle.recv(&mut buf).ok(), Some(5), "still the vehicle");
        assert!(stranger.recv(&mut buf).is_err());
    }
}
