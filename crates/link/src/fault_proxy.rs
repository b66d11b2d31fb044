//! A faulty network on loopback, for tests and rehearsals: a UDP proxy
//! between a controller and a gondola (or `blimp sim-server`) that loses,
//! delays, duplicates and reorders datagrams on a schedule of wall-clock
//! seconds since it started. The link's integration tests fly through it,
//! and `cargo run --release -p blimp-link --example link_faults` runs the
//! recovery campaign of docs/protocol.md ("Recovery") with it.
//!
//! It listens on an ephemeral loopback port: the first sender there is the
//! controller, everything from the upstream address goes back to it. It
//! runs on its own thread until [`FaultProxy::stop`] (or its drop), and
//! holds at most [`MAX_IN_FLIGHT`] datagrams, so a flood cannot make it
//! allocate without bound.

use std::collections::BinaryHeap;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// Datagrams held for delayed delivery at most; more are dropped (and
/// counted), as a router's full queue drops them.
pub const MAX_IN_FLIGHT: usize = 65_536;

/// What goes wrong, in seconds of wall time since the proxy started.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Datagrams to the gondola are lost in these `[start, end)` windows.
    pub cut_to_gondola: Vec<(f64, f64)>,
    /// Datagrams to the controller are lost in these windows.
    pub cut_to_controller: Vec<(f64, f64)>,
    /// Delay added to every datagram, each way, seconds.
    pub delay_s: f64,
    /// A further delay, uniform in `[0, jitter_s]`, per datagram (datagrams
    /// overtake each other: reordering).
    pub jitter_s: f64,
    /// Chance that a datagram is delivered twice.
    pub duplicate: f64,
    /// Datagrams either way are lost at random in these windows...
    pub lossy: Vec<(f64, f64)>,
    /// ...with this chance each.
    pub random_loss: f64,
    /// Seed of the coin flips.
    pub seed: u64,
}

impl Faults {
    /// When the last fault window ends, seconds (0 with none).
    pub fn healed_at_s(&self) -> f64 {
        self.cut_to_gondola
            .iter()
            .chain(&self.cut_to_controller)
            .chain(&self.lossy)
            .map(|w| w.1)
            .fold(0.0, f64::max)
    }
}

fn within(windows: &[(f64, f64)], t_s: f64) -> bool {
    windows.iter().any(|(a, b)| (*a..*b).contains(&t_s))
}

/// What the proxy did with what it was given.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ProxyCounts {
    /// Datagrams received from the controller.
    pub from_controller: u64,
    /// Datagrams received from the gondola.
    pub from_gondola: u64,
    /// Datagrams dropped by a cut or at random.
    pub lost: u64,
    /// Extra copies delivered.
    pub duplicated: u64,
    /// Dropped because [`MAX_IN_FLIGHT`] were held.
    pub overflowed: u64,
}

/// A datagram waiting for its time.
#[derive(Debug, PartialEq, Eq)]
struct Held {
    at: Instant,
    order: u64,
    to_gondola: bool,
    bytes: Vec<u8>,
}

impl Ord for Held {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // The earliest first out of a max-heap.
        (other.at, other.order).cmp(&(self.at, self.order))
    }
}

impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// The running proxy.
pub struct FaultProxy {
    address: SocketAddr,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<io::Result<ProxyCounts>>>,
}

impl FaultProxy {
    /// Start a proxy on a loopback port in front of `upstream`.
    pub fn start(upstream: SocketAddr, faults: Faults) -> io::Result<FaultProxy> {
        let front = UdpSocket::bind(("127.0.0.1", 0))?;
        let back = UdpSocket::bind(("127.0.0.1", 0))?;
        back.connect(upstream)?;
        // Short waits, so the thread notices its stop flag and due datagrams.
        front.set_read_timeout(Some(Duration::from_micros(200)))?;
        back.set_nonblocking(true)?;
        let address = front.local_addr()?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("fault-proxy".into())
            .spawn(move || run(&front, &back, &faults, &flag))?;
        Ok(FaultProxy {
            address,
            stop,
            thread: Some(thread),
        })
    }

    /// Where the controller should send (`udp://` this).
    pub fn address(&self) -> SocketAddr {
        self.address
    }

    /// Stop the proxy and say what it did.
    pub fn stop(mut self) -> io::Result<ProxyCounts> {
        self.finish()
    }

    fn finish(&mut self) -> io::Result<ProxyCounts> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.take() {
            Some(thread) => thread
                .join()
                .unwrap_or_else(|_| Err(io::Error::other("the fault proxy's thread panicked"))),
            None => Ok(ProxyCounts::default()),
        }
    }
}

impl Drop for FaultProxy {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

fn quiet(e: &io::Error) -> bool {
    crate::transport::quiet(e.kind())
}

fn run(
    front: &UdpSocket,
    back: &UdpSocket,
    faults: &Faults,
    stop: &AtomicBool,
) -> io::Result<ProxyCounts> {
    let started = Instant::now();
    let mut rng = Pcg64::seed_from_u64(faults.seed);
    let mut counts = ProxyCounts::default();
    let mut held: BinaryHeap<Held> = BinaryHeap::new();
    let mut controller: Option<SocketAddr> = None;
    let mut order = 0u64;
    let mut buffer = vec![0u8; 65_536];
    let mut schedule = |bytes: &[u8],
                        to_gondola: bool,
                        held: &mut BinaryHeap<Held>,
                        counts: &mut ProxyCounts,
                        rng: &mut Pcg64| {
        let now = Instant::now();
        let t_s = now.duration_since(started).as_secs_f64();
        let cut = if to_gondola {
            &faults.cut_to_gondola
        } else {
            &faults.cut_to_controller
        };
        if within(cut, t_s)
            || (within(&faults.lossy, t_s) && rng.gen_bool(faults.random_loss.clamp(0.0, 1.0)))
        {
            counts.lost += 1;
            return;
        }
        let copies = if rng.gen_bool(faults.duplicate.clamp(0.0, 1.0)) {
            counts.duplicated += 1;
            2
        } else {
            1
        };
        for _ in 0..copies {
            if held.len() >= MAX_IN_FLIGHT {
                counts.overflowed += 1;
                continue;
            }
            let extra = if faults.jitter_s > 0.0 {
                rng.gen_range(0.0..=faults.jitter_s)
            } else {
                0.0
            };
            order += 1;
            held.push(Held {
                at: now + Duration::from_secs_f64((faults.delay_s + extra).max(0.0)),
                order,
                to_gondola,
                bytes: bytes.to_vec(),
            });
        }
    };
    while !stop.load(Ordering::Relaxed) {
        match front.recv_from(&mut buffer) {
            Ok((n, from)) => {
                controller.get_or_insert(from);
                if controller == Some(from) {
                    counts.from_controller += 1;
                    schedule(&buffer[..n], true, &mut held, &mut counts, &mut rng);
                }
            }
            Err(e) if quiet(&e) => {}
            Err(e) => return Err(e),
        }
        loop {
            match back.recv(&mut buffer) {
                Ok(n) => {
                    counts.from_gondola += 1;
                    schedule(&buffer[..n], false, &mut held, &mut counts, &mut rng);
                }
                Err(e) if quiet(&e) => break,
                Err(e) => return Err(e),
            }
        }
        let now = Instant::now();
        while held.peek().is_some_and(|h| h.at <= now) {
            let Some(due) = held.pop() else { break };
            // A peer that is not listening (a gondola restarting) makes
            // sends fail: the network carries on.
            let _ = if due.to_gondola {
                back.send(&due.bytes)
            } else if let Some(to) = controller {
                front.send_to(&due.bytes, to)
            } else {
                Ok(0)
            };
        }
    }
    Ok(counts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datagrams_pass_are_delayed_and_are_cut_on_schedule() {
        let gondola = UdpSocket::bind("127.0.0.1:0").expect("bind");
        gondola
            .set_read_timeout(Some(Duration::from_millis(500)))
            .expect("timeout");
        let faults = Faults {
            delay_s: 0.05,
            cut_to_gondola: vec![(0.3, 10.0)],
            ..Faults::default()
        };
        let proxy = FaultProxy::start(gondola.local_addr().expect("addr"), faults).expect("proxy");
        let controller = UdpSocket::bind("127.0.0.1:0").expect("bind");
        controller
            .set_read_timeout(Some(Duration::from_millis(500)))
            .expect("timeout");
        let sent = Instant::now();
        controller
            .send_to(b"$HB,0*56\n", proxy.address())
            .expect("send");
        let mut buffer = [0u8; 64];
        let (n, back_to) = gondola.recv_from(&mut buffer).expect("delivered");
        assert_eq!(&buffer[..n], b"$HB,0*56\n");
        assert!(sent.elapsed() >= Duration::from_millis(50), "delayed");
        gondola.send_to(b"reply", back_to).expect("reply");
        let (n, _) = controller.recv_from(&mut buffer).expect("delivered back");
        assert_eq!(&buffer[..n], b"reply");
        std::thread::sleep(Duration::from_millis(350));
        controller.send_to(b"lost", proxy.address()).expect("send");
        assert!(gondola.recv_from(&mut buffer).is_err(), "cut");
        let counts = proxy.stop().expect("stopped");
        assert_eq!(counts.from_controller, 2);
        assert_eq!(counts.from_gondola, 1);
        assert_eq!(counts.lost, 1);
    }
}
