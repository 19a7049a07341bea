//! Deadline attribution (real-time runs): which stage made frame k late.
//!
//! Every stage has a deadline inside the 1 ms frame, counted from the moment the plant
//! published the state of frame k ([`DeadlinesConfig`]). At the tick that ends frame k the
//! plant looks at what it received for that frame — the virtual input, the fault estimate, the
//! motor command, each with its frame number and publish stamp — and charges a miss to:
//! - the **controller** when its virtual input of frame k is missing or was published after
//!   its deadline; likewise the **FDD** for its estimate;
//! - the **allocator** when the motor command is missing or late *although* both its inputs
//!   were on time (otherwise the lateness is theirs, not its);
//! - the **plant** itself when the command is missing because the plant started frame k too
//!   late to leave the chain its budget (the plant woke late: an OS stall, not a stage's fault).

use shared_types::messages::{Framed, Stage};
use shared_types::scenario::DeadlinesConfig;

/// What one stage delivered for a frame: (frame, publish stamp ns), or nothing yet.
pub type Delivery = Option<(u64, u64)>;

/// The stages charged with a miss for frame `k` (indexed by [`Stage`] as usize).
pub fn attribute(
    k: u64,
    state_published_ns: u64,
    tick_ns: u64,
    virtual_input: Delivery,
    fault_estimate: Delivery,
    motor_command: Delivery,
    deadlines: &DeadlinesConfig,
) -> [bool; 4] {
    let budget = |us: f64| (us * 1000.0) as u64;
    let late = |d: Delivery, us: f64| match d {
        Some((frame, stamp)) if frame == k && stamp != 0 => {
            stamp.saturating_sub(state_published_ns) > budget(us)
        }
        _ => true,
    };
    let mut charged = [false; 4];
    let command_missing = !matches!(motor_command, Some((f, _)) if f == k);
    if command_missing
        && tick_ns.saturating_sub(state_published_ns) < budget(deadlines.allocator_us)
    {
        charged[Stage::Plant as usize] = true;
        return charged;
    }
    let u_late = late(virtual_input, deadlines.controller_us);
    let e_late = late(fault_estimate, deadlines.fdd_us);
    charged[Stage::Controller as usize] = u_late;
    charged[Stage::Fdd as usize] = e_late;
    charged[Stage::Allocator as usize] =
        !u_late && !e_late && late(motor_command, deadlines.allocator_us);
    charged
}

/// (frame, publish stamp) of a sample.
pub fn delivery<T: Framed>(sample: &T) -> Delivery {
    Some((sample.header().frame, sample.header().publish_stamp_ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    const D: DeadlinesConfig = DeadlinesConfig {
        controller_us: 400.0,
        fdd_us: 400.0,
        allocator_us: 800.0,
    };
    const T0: u64 = 1_000_000_000;
    const TICK: u64 = T0 + 1_000_000;

    fn at(us: u64) -> u64 {
        T0 + us * 1000
    }

    #[test]
    fn an_on_time_frame_charges_nobody() {
        let c = attribute(
            7,
            T0,
            TICK,
            Some((7, at(50))),
            Some((7, at(60))),
            Some((7, at(80))),
            &D,
        );
        assert_eq!(c, [false; 4]);
    }

    #[test]
    fn a_missing_virtual_input_is_the_controllers_miss_not_the_allocators() {
        let c = attribute(7, T0, TICK, Some((6, at(50))), Some((7, at(60))), None, &D);
        assert_eq!(c, [false, true, false, false]);
    }

    #[test]
    fn a_late_estimate_is_the_fdds_even_when_the_command_made_it() {
        let c = attribute(
            7,
            T0,
            TICK,
            Some((7, at(50))),
            Some((7, at(450))),
            Some((7, at(500))),
            &D,
        );
        assert_eq!(c, [false, false, true, false]);
    }

    #[test]
    fn a_late_command_with_inputs_on_time_is_the_allocators() {
        let c = attribute(
            7,
            T0,
            TICK,
            Some((7, at(50))),
            Some((7, at(60))),
            Some((7, at(900))),
            &D,
        );
        assert_eq!(c, [false, false, false, true]);
        let c = attribute(7, T0, TICK, Some((7, at(50))), Some((7, at(60))), None, &D);
        assert_eq!(c, [false, false, false, true]);
    }

    #[test]
    fn a_plant_that_started_the_frame_late_charges_itself() {
        // State published 300 µs before the tick: the chain never had its 800 µs.
        let c = attribute(7, TICK - 300_000, TICK, None, None, None, &D);
        assert_eq!(c, [true, false, false, false]);
    }
}
