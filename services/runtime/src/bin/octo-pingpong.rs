//! `octo-pingpong`: the raw iceoryx2 baseline of the throughput benchmark — two processes
//! bouncing one small sample back and forth with the same ports, notifications and wait loop
//! as the services (publish + notify, spin-and-yield then block). Prints one JSON line with
//! the round-trip statistics.
//!
//! ```text
//! octo-pingpong [--round-trips N] [--wait spin|block]
//! ```

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use octo_runtime::bus::{Bus, quiet_iceoryx2_logs, remove_namespace};
use octo_runtime::clock::monotonic_ns;
use octo_runtime::spec::{Namespace, WaitStrategy};
use octo_runtime::wait::{Flow, run_loop};

#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[type_name("octoftc::bench::Ball/v1")]
#[repr(C)]
struct Ball {
    seq: u64,
    payload: [f64; 12],
}

struct Side {
    out: Publisher<ipc::Service, Ball, ()>,
    wake_other: Notifier<ipc::Service>,
    inbox: Subscriber<ipc::Service, Ball, ()>,
    wake_me: Listener<ipc::Service>,
}

fn side(bus: &Bus, me: &str, other: &str) -> Side {
    let node = bus.node();
    let topic = |n: &str| ServiceName::new(n).unwrap_or_else(|e| panic!("service name {n}: {e:?}"));
    let pubsub = |n: &str| {
        node.service_builder(&topic(n))
            .publish_subscribe::<Ball>()
            .subscriber_max_buffer_size(8)
            .history_size(0)
            .open_or_create()
            .unwrap_or_else(|e| panic!("{n}: {e:?}"))
    };
    let event = |n: &str| {
        node.service_builder(&topic(n))
            .event()
            .open_or_create()
            .unwrap_or_else(|e| panic!("{n}: {e:?}"))
    };
    Side {
        out: pubsub(&format!("bench/{other}"))
            .publisher_builder()
            .create()
            .unwrap_or_else(|e| panic!("{e:?}")),
        wake_other: event(&format!("bench/wake/{other}"))
            .notifier_builder()
            .create()
            .unwrap_or_else(|e| panic!("{e:?}")),
        inbox: pubsub(&format!("bench/{me}"))
            .subscriber_builder()
            .create()
            .unwrap_or_else(|e| panic!("{e:?}")),
        wake_me: event(&format!("bench/wake/{me}"))
            .listener_builder()
            .create()
            .unwrap_or_else(|e| panic!("{e:?}")),
    }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

fn main() {
    quiet_iceoryx2_logs();
    let args: Vec<String> = std::env::args().collect();
    let round_trips: u64 = arg(&args, "--round-trips")
        .and_then(|v| v.parse().ok())
        .unwrap_or(200_000);
    let wait = match arg(&args, "--wait").as_deref() {
        Some("block") => WaitStrategy::Block,
        _ => WaitStrategy::SpinYield {
            spin_us: WaitStrategy::DEFAULT_SPIN_US,
        },
    };
    if let (Some(root), Some(prefix)) = (arg(&args, "--pong-root"), arg(&args, "--pong-prefix")) {
        let ns = Namespace {
            root_path: root.into(),
            prefix,
        };
        let bus = Bus::join(&ns, "pong").unwrap_or_else(|e| panic!("{e}"));
        let s = side(&bus, "pong", "ping");
        let mut left = round_trips;
        let _ = run_loop(&s.wake_me, wait, &mut left, |left| {
            match s.inbox.receive() {
                Ok(Some(ball)) => {
                    let _ = s.out.send_copy(*ball);
                    let _ = s.wake_other.notify();
                    *left -= 1;
                    if *left == 0 { Flow::Stop } else { Flow::Worked }
                }
                _ => Flow::Idle,
            }
        });
        return;
    }
    let root = octo_runtime::runs_root::prepare().unwrap_or_else(|e| panic!("{e}"));
    let (_, ns) = Namespace::fresh(&root);
    let bus = Bus::join(&ns, "ping").unwrap_or_else(|e| panic!("{e}"));
    let s = side(&bus, "ping", "pong");
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    let mut child = std::process::Command::new(exe)
        .args([
            "--round-trips",
            &round_trips.to_string(),
            "--pong-root",
            ns.root_path.to_str().unwrap_or("/tmp"),
            "--pong-prefix",
            &ns.prefix,
        ])
        .args(if wait == WaitStrategy::Block {
            vec!["--wait", "block"]
        } else {
            vec![]
        })
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start the pong process: {e}"));
    // Let the pong side connect before timing.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let mut rtts: Vec<u64> = Vec::with_capacity(round_trips as usize);
    let mut state = (0u64, monotonic_ns());
    let send = |seq: u64| {
        let _ = s.out.send_copy(Ball {
            seq,
            payload: [0.0; 12],
        });
        let _ = s.wake_other.notify();
    };
    send(0);
    let start = monotonic_ns();
    let _ = run_loop(&s.wake_me, wait, &mut state, |(seq, sent)| {
        match s.inbox.receive() {
            Ok(Some(ball)) if ball.seq == *seq => {
                let now = monotonic_ns();
                rtts.push(now - *sent);
                *seq += 1;
                if *seq == round_trips {
                    return Flow::Stop;
                }
                *sent = monotonic_ns();
                send(*seq);
                Flow::Worked
            }
            Ok(Some(_)) => Flow::Worked,
            _ => Flow::Idle,
        }
    });
    let total_s = (monotonic_ns() - start) as f64 / 1e9;
    let _ = child.wait();
    drop(s);
    drop(bus);
    let _ = remove_namespace(&ns);
    rtts.sort_unstable();
    let pct = |q: f64| {
        rtts.get(((rtts.len() as f64 * q) as usize).min(rtts.len().saturating_sub(1)))
            .copied()
            .unwrap_or(0) as f64
            / 1000.0
    };
    let mean_us = rtts.iter().sum::<u64>() as f64 / rtts.len().max(1) as f64 / 1000.0;
    println!(
        "{{\"round_trips\": {}, \"rtt_mean_us\": {mean_us:.3}, \"rtt_p50_us\": {:.3}, \"rtt_p99_us\": {:.3}, \"rtt_max_us\": {:.3}, \"round_trips_per_s\": {:.0}}}",
        rtts.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        rtts.len() as f64 / total_s
    );
}
