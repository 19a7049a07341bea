//! `octo monitor --foxglove`: a live run served over the Foxglove WebSocket protocol on
//! 127.0.0.1, with the flight log's channels (`octo-flightlog`'s table and encodings), so a user
//! watches the vehicle in Foxglove while it flies.
//!
//! Read-only like the other views: one more iceoryx2 node that subscribes to the frame topics
//! and the events and publishes nothing (a full queue drops its oldest sample, so a slow viewer
//! holds no stage back). What a live view cannot have: the plant's truth (only the plant knows
//! it), so the 3-D vehicle stands where the measurement puts it and its rotors are coloured by
//! the FDD's estimated health.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant, SystemTime};

use foxglove::messages::{FrameTransforms, SceneUpdate};
use foxglove::{Channel, ChannelBuilder, Context, WebSocketServer};
use octo_flightlog::messages::{self, LogEvent, Reference};
use octo_flightlog::scene;
use octo_runtime::bus::{Bus, BusError};
use octo_runtime::spec::RunSpec;
use octo_supervisor::LiveRun;
use shared_types::messages::{FaultEstimate, MotorCommand, StateSample, VirtualInput, topics};

/// Why the live view stopped or could not start.
#[derive(Debug, thiserror::Error)]
pub enum LiveViewError {
    /// The port could not be bound (in use, or not allowed): bad input.
    #[error("cannot serve on 127.0.0.1:{port}: {detail}")]
    Bind { port: u16, detail: String },
    /// The run's namespace could not be joined.
    #[error("cannot attach to run {run}: {source}")]
    Attach { run: String, source: BusError },
    /// The run's spec could not be read.
    #[error("cannot read run {run}'s spec: {detail}")]
    Spec { run: String, detail: String },
}

/// The channels of the live view, in a context of their own (nothing else logs into it).
struct Channels {
    measurement: Channel<StateSample>,
    reference: Channel<Reference>,
    virtual_input: Channel<VirtualInput>,
    estimate: Channel<FaultEstimate>,
    command: Channel<MotorCommand>,
    events: Channel<LogEvent>,
    tf: Channel<FrameTransforms>,
    scene: Channel<SceneUpdate>,
}

impl Channels {
    fn new(ctx: &Arc<Context>) -> Self {
        fn channel<T: foxglove::Encode>(
            ctx: &Arc<Context>,
            spec: messages::ChannelSpec,
        ) -> Channel<T> {
            ChannelBuilder::new(spec.topic)
                .context(ctx)
                .add_metadata("description", spec.what)
                .build::<T>()
        }
        Self {
            measurement: channel(ctx, messages::MEASUREMENT),
            reference: channel(ctx, messages::REFERENCE),
            virtual_input: channel(ctx, messages::VIRTUAL_INPUT),
            estimate: channel(ctx, messages::FAULT_ESTIMATE),
            command: channel(ctx, messages::MOTOR_COMMAND),
            events: channel(ctx, messages::EVENTS),
            tf: channel(ctx, messages::TF),
            scene: channel(ctx, messages::SCENE),
        }
    }
}

/// How often the view polls the run's topics.
const POLL: Duration = Duration::from_millis(2);

/// Serves `run` on 127.0.0.1:`port` (0: any free port) until the run ends or `interrupt` is
/// set; `listening` is told the port once the server listens.
pub fn serve(
    run: &LiveRun,
    port: u16,
    interrupt: &AtomicBool,
    listening: impl FnOnce(u16),
) -> Result<(), LiveViewError> {
    let spec = RunSpec::load(&run.run_dir).map_err(|e| LiveViewError::Spec {
        run: run.run_id.clone(),
        detail: e.to_string(),
    })?;
    octo_runtime::bus::quiet_iceoryx2_logs();
    let attach = |source| LiveViewError::Attach {
        run: run.run_id.clone(),
        source,
    };
    let bus = Bus::join(&run.namespace, "octo-foxglove").map_err(attach)?;
    let state = bus.inbox(topics::STATE).map_err(attach)?;
    let virtual_input = bus.inbox(topics::VIRTUAL_INPUT).map_err(attach)?;
    let estimate = bus.inbox(topics::FAULT_ESTIMATE).map_err(attach)?;
    let command = bus.inbox(topics::MOTOR_COMMAND).map_err(attach)?;
    let events = bus.inbox(topics::EVENTS).map_err(attach)?;

    let ctx = Context::new();
    let ch = Channels::new(&ctx);
    let server = WebSocketServer::new()
        .name(format!("octoftc run {}", run.run_id))
        .bind("127.0.0.1", port)
        .context(&ctx)
        .start_blocking()
        .map_err(|e| LiveViewError::Bind {
            port,
            detail: e.to_string(),
        })?;
    listening(server.port());

    let brief = &spec.brief;
    let mut health = [1.0; octo_model::ROTOR_COUNT];
    let mut last_scene = None::<Instant>;
    let mut last_alive_check = Instant::now();
    let result = loop {
        if interrupt.load(Ordering::Relaxed) {
            break Ok(());
        }
        if last_alive_check.elapsed() >= Duration::from_millis(500) {
            last_alive_check = Instant::now();
            if !run.is_alive() {
                break Ok(());
            }
        }
        let now = SystemTime::now();
        let mut forward = || -> Result<(), BusError> {
            while let Some(s) = state.next()? {
                ch.measurement.log_with_time(&s, now);
                if s.header.frame.is_multiple_of(messages::TF_EVERY_FRAMES) {
                    let q = scene::quaternion_of_euler(s.attitude_rad);
                    ch.tf
                        .log_with_time(&scene::transform(0, s.position_m, q), now);
                }
            }
            while let Some(u) = virtual_input.next()? {
                ch.virtual_input.log_with_time(&u, now);
                ch.reference.log_with_time(&messages::reference_of(&u), now);
            }
            while let Some(e) = estimate.next()? {
                ch.estimate.log_with_time(&e, now);
                health = e.health;
            }
            while let Some(c) = command.next()? {
                ch.command.log_with_time(&c, now);
            }
            while let Some(e) = events.next()? {
                ch.events.log_with_time(&LogEvent::of(&e), now);
            }
            Ok(())
        };
        if let Err(e) = forward() {
            break Err(attach(e));
        }
        // The scene once a second (a viewer that connects later gets it soon).
        if last_scene.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            last_scene = Some(Instant::now());
            ch.scene
                .log_with_time(&scene::vehicle(0, &brief.vehicle, &health), now);
            ch.scene.log_with_time(
                &scene::reference_path(0, brief.trajectory, brief.duration_s),
                now,
            );
        }
        std::thread::sleep(POLL);
    };
    server.stop().wait_blocking();
    if !run.is_alive() {
        octo_runtime::bus::quiet_iceoryx2_logs_after_the_run();
    }
    result
}
