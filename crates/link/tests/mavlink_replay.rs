//! MAVLink signing across a restart, on loopback: frames a ground station
//! sent before the simulated vehicle restarted are refused after it (the
//! vehicle keeps its signing timestamps beside the key), counted as
//! replayed; and a second keyholder's frames neither command the vehicle
//! nor redirect its stream while the ground station flying it is alive.
//!
//! What broke before: frames captured 0.4 s before a sim-server restart
//! drove it for 238 of 241 ticks, and any signed frame from system 255
//! redirected the stream.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use blimp_link::auth::LinkKey;
use blimp_link::mav::dialect::{MavMessage, RC_CHANNELS_OVERRIDE_DATA};
use blimp_link::mav::replay::state_path_for;
use blimp_link::mav::{serve_mavlink, FrameWriter};
use blimp_link::{ServerOptions, ServerReport};
use blimp_sim::SimConfig;

const SPEED: f64 = 10.0;

fn free_port() -> SocketAddr {
    UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a port")
}

fn options(listen: SocketAddr, key: &LinkKey, state: &std::path::Path) -> ServerOptions {
    ServerOptions {
        listen,
        speed: SPEED,
        seed: 1,
        failsafe_timeout_s: 2.0,
        failsafe_command: 0.0,
        seconds: None,
        truth_log: None,
        key: Some(key.clone()),
        signing_state: Some(state.to_path_buf()),
    }
}

fn start(options: ServerOptions) -> (Arc<AtomicBool>, JoinHandle<ServerReport>) {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    let thread = std::thread::spawn(move || {
        serve_mavlink(SimConfig::default(), &options, &flag).expect("the vehicle serves")
    });
    std::thread::sleep(Duration::from_millis(100));
    (stop, thread)
}

fn throttle(pwm: u16) -> MavMessage {
    MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
        chan1_raw: u16::MAX,
        chan2_raw: u16::MAX,
        chan3_raw: pwm,
        chan4_raw: u16::MAX,
        chan5_raw: u16::MAX,
        chan6_raw: u16::MAX,
        chan7_raw: u16::MAX,
        chan8_raw: u16::MAX,
        target_system: 1,
        target_component: 1,
    })
}

/// Datagrams that arrive at `socket` within `wait`.
fn count_arrivals(socket: &UdpSocket, wait: Duration) -> usize {
    socket
        .set_read_timeout(Some(Duration::from_millis(20)))
        .expect("timeout");
    let until = Instant::now() + wait;
    let mut buffer = [0u8; 512];
    let mut n = 0;
    while Instant::now() < until {
        if socket.recv(&mut buffer).is_ok() {
            n += 1;
        }
    }
    n
}

#[test]
fn frames_from_before_a_restart_are_refused_after_it() {
    let key = LinkKey::generate().expect("random");
    let dir = tempfile::tempdir().expect("a folder");
    let state = state_path_for(&dir.path().join("link.key"));
    let listen = free_port();
    let (stop, server) = start(options(listen, &key, &state));
    let gcs = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let mut writer = FrameWriter::new(255, 190, Some(key.mavlink_secret()));
    let mut captured = Vec::new();
    for _ in 0..20 {
        let frame = writer.encode(&throttle(1700));
        gcs.send_to(&frame, listen).expect("send");
        captured.push(frame);
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let before = server.join().expect("joined");
    assert!(before.commands >= 15, "obeyed before: {before:?}");
    assert!(state.exists(), "the timestamps were kept");
    // The restarted vehicle: the same frames, replayed.
    let (stop, server) = start(options(listen, &key, &state));
    let replayer = UdpSocket::bind("127.0.0.1:0").expect("bind");
    for frame in &captured {
        replayer.send_to(frame, listen).expect("send");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let after = server.join().expect("joined");
    let frames = after.mavlink.expect("MAVLink counts");
    assert_eq!(after.commands, 0, "a replay obeyed: {after:?}");
    assert_eq!(frames.replayed, captured.len() as u64, "{frames:?}");
    // A fresh frame of the same ground station is obeyed.
    let (stop, server) = start(options(listen, &key, &state));
    gcs.send_to(&writer.encode(&throttle(1600)), listen)
        .expect("send");
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    assert_eq!(server.join().expect("joined").commands, 1);
}

#[test]
fn a_second_keyholder_neither_commands_nor_redirects_the_stream() {
    let key = LinkKey::generate().expect("random");
    let dir = tempfile::tempdir().expect("a folder");
    let state = state_path_for(&dir.path().join("link.key"));
    let listen = free_port();
    let (stop, server) = start(options(listen, &key, &state));
    let ours = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let theirs = UdpSocket::bind("127.0.0.1:0").expect("bind");
    let mut our_writer = FrameWriter::new(255, 190, Some(key.mavlink_secret()));
    let mut their_writer = FrameWriter::new(255, 230, Some(key.mavlink_secret()));
    let heartbeat = MavMessage::HEARTBEAT(Default::default());
    // Ours flies it; theirs says hello and tries to command, from elsewhere.
    let deadline = Instant::now() + Duration::from_millis(600);
    while Instant::now() < deadline {
        ours.send_to(&our_writer.encode(&throttle(1700)), listen)
            .expect("send");
        theirs
            .send_to(&their_writer.encode(&heartbeat), listen)
            .expect("send");
        theirs
            .send_to(&their_writer.encode(&throttle(1100)), listen)
            .expect("send");
        std::thread::sleep(Duration::from_millis(20));
    }
    let to_ours = count_arrivals(&ours, Duration::from_millis(200));
    let to_theirs = count_arrivals(&theirs, Duration::from_millis(50));
    stop.store(true, Ordering::Relaxed);
    let report = server.join().expect("joined");
    let frames = report.mavlink.expect("counts");
    assert!(to_ours > 0, "the stream stayed with ours");
    assert_eq!(to_theirs, 0, "the other keyholder got the stream");
    assert!(frames.other_systems >= 20, "{frames:?}");
    assert!(report.commands >= 20, "{report:?}");
}
