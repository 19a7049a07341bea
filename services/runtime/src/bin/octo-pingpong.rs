//! `octo-pingpong`: the raw iceoryx2 baselines of the throughput benchmark, with the same
//! ports, notifications and wait loop as the services (publish + notify, spin-and-yield then
//! block) and nothing else to do. Prints one JSON line with the round-trip statistics.
//!
//! ```text
//! octo-pingpong [--round-trips N] [--wait spin|block] [--chain] [--cpus P,C,F,A]
//! ```
//!
//! - default: two processes bounce one sample back and forth; one hop is half a round trip.
//! - `--chain`: four processes in the lockstep frame's topology — "plant" publishes to
//!   "controller" and "fdd", each of which publishes to "allocator", which answers "plant"
//!   once it has both — three serial hops and five notifications per round trip, with no
//!   computation. What the chain's topology costs on this machine's cores, the floor under
//!   the lockstep chain.
//! - `--cpus P,C,F,A`: pin the four chain processes (plant, controller, fdd, allocator) to
//!   these CPUs (the placement experiment); with two processes, the first two are used.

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

/// One process of the benchmark: where it publishes (and whom it wakes), what it reads.
struct Side {
    outs: Vec<(Publisher<ipc::Service, Ball, ()>, Notifier<ipc::Service>)>,
    inboxes: Vec<Subscriber<ipc::Service, Ball, ()>>,
    wake_me: Listener<ipc::Service>,
}

/// Who talks to whom: `(role, targets)`; every role reads one inbox per role that targets it.
const PAIR: &[(&str, &[&str])] = &[("ping", &["pong"]), ("pong", &["ping"])];
const CHAIN: &[(&str, &[&str])] = &[
    ("plant", &["controller", "fdd"]),
    ("controller", &["allocator"]),
    ("fdd", &["allocator"]),
    ("allocator", &["plant"]),
];

fn side(bus: &Bus, topology: &[(&str, &[&str])], me: &str) -> Side {
    let node = bus.node();
    let name = |n: &str| ServiceName::new(n).unwrap_or_else(|e| panic!("service name {n}: {e:?}"));
    let pubsub = |n: &str| {
        node.service_builder(&name(n))
            .publish_subscribe::<Ball>()
            .subscriber_max_buffer_size(8)
            .history_size(0)
            .open_or_create()
            .unwrap_or_else(|e| panic!("{n}: {e:?}"))
    };
    let event = |n: &str| {
        node.service_builder(&name(n))
            .event()
            .open_or_create()
            .unwrap_or_else(|e| panic!("{n}: {e:?}"))
    };
    let targets = topology
        .iter()
        .find(|(r, _)| *r == me)
        .map_or(&[][..], |(_, t)| *t);
    let outs = targets
        .iter()
        .map(|t| {
            let publisher = pubsub(&format!("bench/{me}-{t}"))
                .publisher_builder()
                .create()
                .unwrap_or_else(|e| panic!("{e:?}"));
            let notifier = event(&format!("bench/wake/{t}"))
                .notifier_builder()
                .create()
                .unwrap_or_else(|e| panic!("{e:?}"));
            (publisher, notifier)
        })
        .collect();
    let inboxes = topology
        .iter()
        .filter(|(_, t)| t.contains(&me))
        .map(|(from, _)| {
            pubsub(&format!("bench/{from}-{me}"))
                .subscriber_builder()
                .create()
                .unwrap_or_else(|e| panic!("{e:?}"))
        })
        .collect();
    Side {
        outs,
        inboxes,
        wake_me: event(&format!("bench/wake/{me}"))
            .listener_builder()
            .create()
            .unwrap_or_else(|e| panic!("{e:?}")),
    }
}

impl Side {
    fn send(&self, seq: u64) {
        for (p, n) in &self.outs {
            let _ = p.send_copy(Ball {
                seq,
                payload: [0.0; 12],
            });
            let _ = n.notify();
        }
    }

    /// Takes what arrived; true once every inbox has delivered `seq`.
    fn collect(&self, seq: u64, got: &mut [bool]) -> bool {
        for (inbox, got) in self.inboxes.iter().zip(got.iter_mut()) {
            while let Ok(Some(ball)) = inbox.receive() {
                if ball.seq == seq {
                    *got = true;
                }
            }
        }
        got.iter().all(|g| *g)
    }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1).cloned())
}

/// A forwarding role: waits for `seq` on every inbox, passes it on, `round_trips` times.
fn forward(s: &Side, wait: WaitStrategy, round_trips: u64) {
    let mut state = (0u64, vec![false; s.inboxes.len()]);
    let _ = run_loop(&s.wake_me, wait, &mut state, |(seq, got)| {
        if !s.collect(*seq, got) {
            return Flow::Idle;
        }
        s.send(*seq);
        got.iter_mut().for_each(|g| *g = false);
        *seq += 1;
        if *seq == round_trips {
            Flow::Stop
        } else {
            Flow::Worked
        }
    });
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
    let chain = args.iter().any(|a| a == "--chain");
    let topology = if chain { CHAIN } else { PAIR };
    let cpus: Vec<usize> = arg(&args, "--cpus")
        .map(|v| {
            v.split(',')
                .map(|c| {
                    c.trim()
                        .parse()
                        .unwrap_or_else(|_| panic!("--cpus {v}: `{c}` is not a CPU number"))
                })
                .collect()
        })
        .unwrap_or_default();
    let pin = |role: &str| {
        let i = topology.iter().position(|(r, _)| *r == role).unwrap_or(0);
        if let Some(cpu) = cpus.get(i) {
            octo_runtime::sys::pin_to_cpu(*cpu)
                .unwrap_or_else(|e| panic!("cannot pin {role} to CPU {cpu}: {e}"));
        }
    };
    if let (Some(root), Some(prefix), Some(role)) = (
        arg(&args, "--child-root"),
        arg(&args, "--child-prefix"),
        arg(&args, "--role"),
    ) {
        pin(&role);
        let ns = Namespace {
            root_path: root.into(),
            prefix,
        };
        let bus = Bus::join(&ns, &role).unwrap_or_else(|e| panic!("{e}"));
        forward(&side(&bus, topology, &role), wait, round_trips);
        return;
    }
    let (first, _) = topology[0];
    pin(first);
    let root = octo_runtime::runs_root::prepare().unwrap_or_else(|e| panic!("{e}"));
    let (_, ns) = Namespace::fresh(&root);
    let bus = Bus::join(&ns, first).unwrap_or_else(|e| panic!("{e}"));
    let s = side(&bus, topology, first);
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("{e}"));
    let mut children: Vec<std::process::Child> = topology[1..]
        .iter()
        .map(|(role, _)| {
            std::process::Command::new(&exe)
                .args(args.iter().skip(1))
                .args([
                    "--role",
                    role,
                    "--child-root",
                    ns.root_path.to_str().unwrap_or("/tmp"),
                    "--child-prefix",
                    &ns.prefix,
                ])
                .spawn()
                .unwrap_or_else(|e| panic!("cannot start the {role} process: {e}"))
        })
        .collect();
    // Let the other processes connect before timing.
    std::thread::sleep(std::time::Duration::from_millis(300));
    let mut rtts: Vec<u64> = Vec::with_capacity(round_trips as usize);
    let mut state = (0u64, monotonic_ns(), vec![false; s.inboxes.len()]);
    s.send(0);
    let start = monotonic_ns();
    let _ = run_loop(&s.wake_me, wait, &mut state, |(seq, sent, got)| {
        if !s.collect(*seq, got) {
            return Flow::Idle;
        }
        rtts.push(monotonic_ns() - *sent);
        got.iter_mut().for_each(|g| *g = false);
        *seq += 1;
        if *seq == round_trips {
            return Flow::Stop;
        }
        *sent = monotonic_ns();
        s.send(*seq);
        Flow::Worked
    });
    let total_s = (monotonic_ns() - start) as f64 / 1e9;
    for c in &mut children {
        let _ = c.wait();
    }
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
        "{{\"processes\": {}, \"round_trips\": {}, \"rtt_mean_us\": {mean_us:.3}, \"rtt_p50_us\": {:.3}, \"rtt_p99_us\": {:.3}, \"rtt_max_us\": {:.3}, \"round_trips_per_s\": {:.0}}}",
        topology.len(),
        rtts.len(),
        pct(0.5),
        pct(0.99),
        pct(1.0),
        rtts.len() as f64 / total_s
    );
}
