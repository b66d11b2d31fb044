//! The served blimp's truth log is the simulator's own flight: replaying
//! the commands it says were applied through a `SimEnv` of the same seed
//! gives, tick by tick, the heights and the gust forces it wrote. The
//! identification benchmark checks identified gust statistics against
//! that column (`scripts/identify-variants-table.py`).

use std::net::UdpSocket;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_core::{Env, GroundTruth, MotorCommand};
use blimp_link::{serve, ServerOptions};
use blimp_sim::{SimConfig, SimEnv};

#[test]
fn the_truth_log_holds_the_simulators_heights_and_gusts() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let log = dir.path().join("truth.csv");
    let listen = UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a loopback port");
    let seed = 7;
    let options = ServerOptions {
        listen,
        // No controller ever connects: 30 s of failsafe at 1000x, 30 ms.
        speed: 1000.0,
        seed,
        failsafe_timeout_s: 2.0,
        failsafe_command: 0.0,
        seconds: Some(30.0),
        truth_log: Some(log.clone()),
        key: None,
        signing_state: None,
    };
    serve(
        SimConfig::default(),
        &options,
        &Arc::new(AtomicBool::new(false)),
    )
    .expect("the server runs");

    let mut reader = csv::Reader::from_path(&log).expect("the truth log");
    let header = reader.headers().expect("a header").clone();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no {name} column in {header:?}"))
    };
    let (height, command, gust) = (
        column("height_m"),
        column("command"),
        column("gust_force_n"),
    );
    let mut env = SimEnv::new(SimConfig::default()).expect("the default simulator");
    env.reset(seed).expect("a reset");
    let mut rows = 0;
    let mut gusts = Vec::new();
    for record in reader.records() {
        let record = record.expect("a whole row");
        let number = |i: usize| record[i].parse::<f64>().expect("a number");
        let (motor, _) = MotorCommand::clamped(number(command));
        env.step(motor).expect("a step");
        let truth = env.true_state().expect("a simulator knows its state");
        assert_eq!(number(height), truth.height_m, "row {rows}");
        assert_eq!(Some(number(gust)), env.gust_n(), "row {rows}");
        gusts.push(number(gust));
        rows += 1;
    }
    assert_eq!(rows, 300, "one row per 0.1 s tick of 30 s");
    // A draught that moves: the column is not a constant.
    let spread = gusts.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        - gusts.iter().cloned().fold(f64::INFINITY, f64::min);
    assert!(spread > 1e-4, "the gust force spans only {spread} N");
}
