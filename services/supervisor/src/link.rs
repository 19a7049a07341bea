//! The bus side of the supervisor: the control command it sends, the status and telemetry it
//! collects, the last frame each stage published, and the events it publishes for monitors.

use std::collections::BTreeMap;

use octo_runtime::bus::{Bus, BusError, EventOutbox, Inbox, Outbox};
use shared_types::messages::{
    Control, ControlCommand, FaultEstimate, MotorCommand, RestartKind, Stage, StateSample, Status,
    Telemetry, Validate, VirtualInput, topics,
};

use crate::policy::Report;

/// The supervisor's ports and what it gathered from them.
pub(crate) struct Link {
    control: Outbox<Control>,
    status: Inbox<Status>,
    telemetry: Inbox<Telemetry>,
    outputs: Outputs,
    seq: u64,
    last_status: BTreeMap<u32, Status>,
    /// Restart reports since [`Link::take_restart_reports`] (by `Stage as usize`).
    restart_reports: [Option<(RestartKind, u64)>; 4],
    /// Status and telemetry samples refused (unknown stage or state).
    pub(crate) refused: u64,
    pub(crate) last_telemetry: BTreeMap<u32, Telemetry>,
    /// Telemetry of service instances that died (their counts still belong to the run).
    pub(crate) lost_telemetry: Vec<Telemetry>,
    /// Incidents and restarts, for monitors.
    pub(crate) events: EventOutbox,
}

/// The supervisor's view of each stage's output: the last frame it published.
struct Outputs {
    state: Inbox<StateSample>,
    virtual_input: Inbox<VirtualInput>,
    fault_estimate: Inbox<FaultEstimate>,
    motor_command: Inbox<MotorCommand>,
    last_frame: [Option<u64>; 4],
}

impl Outputs {
    fn drain(&mut self) -> Result<(), BusError> {
        let frames = [
            self.state.latest()?.map(|s| s.header.frame),
            self.virtual_input.latest()?.map(|s| s.header.frame),
            self.fault_estimate.latest()?.map(|s| s.header.frame),
            self.motor_command.latest()?.map(|s| s.header.frame),
        ];
        for (last, new) in self.last_frame.iter_mut().zip(frames) {
            if let Some(f) = new {
                *last = Some(last.map_or(f, |l| l.max(f)));
            }
        }
        Ok(())
    }
}

impl Link {
    /// Opens the supervisor's ports on `bus`.
    pub(crate) fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Link {
            control: bus.outbox(topics::CONTROL)?,
            status: bus.inbox(topics::STATUS)?,
            telemetry: bus.inbox(topics::TELEMETRY)?,
            outputs: Outputs {
                state: bus.inbox(topics::STATE)?,
                virtual_input: bus.inbox(topics::VIRTUAL_INPUT)?,
                fault_estimate: bus.inbox(topics::FAULT_ESTIMATE)?,
                motor_command: bus.inbox(topics::MOTOR_COMMAND)?,
                last_frame: [None; 4],
            },
            seq: 0,
            last_status: BTreeMap::new(),
            restart_reports: [None; 4],
            refused: 0,
            last_telemetry: BTreeMap::new(),
            lost_telemetry: Vec::new(),
            events: EventOutbox::open(bus)?,
        })
    }

    /// Sends the control command `command` (`CONTROL_*`).
    pub(crate) fn command(
        &mut self,
        command: ControlCommand,
        start_stamp_ns: u64,
    ) -> Result<(), BusError> {
        self.seq += 1;
        self.control
            .send(Control::new(self.seq, command, start_stamp_ns))
    }

    /// Takes in everything published since the last call.
    pub(crate) fn drain(&mut self) -> Result<(), BusError> {
        // A report with an unknown stage or state is refused (counted), never guessed at.
        while let Some(s) = self.status.next()? {
            match s.validate() {
                Ok(()) => {
                    if let Ok(kind @ (RestartKind::Warm | RestartKind::Cold)) = s.restart()
                        && let Some(slot) = self.restart_reports.get_mut(s.stage as usize)
                    {
                        *slot = Some((kind, s.frame));
                    }
                    self.last_status.insert(s.stage, s);
                }
                Err(_) => self.refused += 1,
            }
        }
        while let Some(t) = self.telemetry.next()? {
            match t.validate() {
                Ok(()) => {
                    self.last_telemetry.insert(t.stage, t);
                }
                Err(_) => self.refused += 1,
            }
        }
        self.outputs.drain()
    }

    /// The restart reports since the last call.
    pub(crate) fn take_restart_reports(&mut self) -> [Option<(RestartKind, u64)>; 4] {
        std::mem::take(&mut self.restart_reports)
    }

    /// Keeps the counts of a dead instance of `stage` and forgets its status.
    pub(crate) fn forget(&mut self, stage: Stage) {
        if let Some(t) = self.last_telemetry.remove(&(stage as u32)) {
            self.lost_telemetry.push(t);
        }
        self.last_status.remove(&(stage as u32));
    }

    /// Each stage's last status report (by `Stage as usize`).
    pub(crate) fn reports(&self) -> [Option<Report>; 4] {
        Stage::ALL.map(|stage| {
            let s = self.last_status.get(&stage.code())?;
            Some(Report {
                state: s.state().ok()?,
                frame: s.frame,
            })
        })
    }

    /// The last frame each stage published (by `Stage as usize`).
    pub(crate) fn output_frames(&self) -> [Option<u64>; 4] {
        self.outputs.last_frame
    }
}
