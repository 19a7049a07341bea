//! The run metrics (`docs/cli.md`, "The summary") and the summary they produce — the one place
//! where they are defined. Every way of running a scenario feeds a [`MetricsRecorder`] frame by
//! frame ([`MetricsRecorder::record`]) and reads the summary's parts from it.
//!
//! Definitions:
//! - **Tracking error** e(k) = ‖p(k) − p_ref(k)‖ (true position, not the measured one).
//!   `tracking.rms_error_m` and `tracking.max_error_m` cover frames with t ≥ `settle_s`.
//! - **Per fault**: the window runs from the fault's first frame to the next later fault's
//!   first frame (or the end of the run). `max_deviation_m` is the largest e in the window.
//!   With e_pre the largest e in the `pre_fault_window_s` before the fault, the **recovery
//!   band** is max(`recovery_band_factor` × e_pre, e_pre + `recovery_peak_fraction` ×
//!   (`max_deviation_m` − e_pre), `recovery_band_m`): relative to the flight's own error before
//!   the fault and to the fault's own excursion, so no fixed figure decides a ranking
//!   (`recovery_band_m`, an absolute floor, is 0 by default). `recovery_s` is the time from the fault to the
//!   first frame after which e stays inside the band for the rest of the window: 0 when e never
//!   leaves the band, `null` when e is still outside it when the window ends.
//! - **Effort**: ∫|u_f| dt, ∫|τφ| dt, ∫|τθ| dt, ∫|τψ| dt of the controller's virtual input over
//!   the whole run (rectangle rule, one frame each).
//! - **Smoothness**: total variation Σₖ Σᵢ |ωᵢ(k+1) − ωᵢ(k)| of the rotor speed commands and of
//!   the actual rotor speeds over the run, rad/s. Chattering shows up as a large command value.
//! - **Actuation**: `rail_fraction` is the share of frames in which at least one motor
//!   command is at the nominal speed range's lower or upper end (a motor commanded 0 because
//!   it is declared failed counts too: read it on fault-free flights or before the first
//!   fault); `torque_limited_fraction` the share of frames in which at least one driven
//!   motor's torque sits at its limit ±Q_max (its ESC asks for more than it can give: the
//!   speed loop is saturated; 0 in a world without a torque limit); `max_motor_torque_n_m` the largest |Q_m| any motor gave over the run (the
//!   plant's truth; without rotor inertia the drag torque); `rms_speed_tracking_rad_s` the
//!   RMS over rotors and frames of the command sent minus the true rotor speed;
//!   `max_yaw_rate_rad_s` the largest |r| of the true body rate in frames with t ≥ `settle_s`.
//! - **Crash**: a state that is no longer finite, or the altitude below
//!   −[`GROUND_TOLERANCE_M`] (the ground is z = 0), or the tilt (angle between body z and
//!   world z): where the ground holds nothing up (the ideal profile), a tilt above 60°
//!   ([`is_crashed`]); where it holds the vehicle up (`[world.ground] contact`), a tilt past
//!   90° in the air, or a foot touching the ground while the vehicle sinks faster than
//!   `touchdown_speed_max_m_s` or is tilted past `strike_tilt_rad`
//!   ([`is_crashed_over_ground`]; the plant knows which applies). A crashed run stops at the
//!   crash frame.

//!
//! # Layout
//! - [`summary`]: the summary schema ([`Summary`] and its parts).
//! - [`report`]: the multi-process run report ([`Incident`], [`Timing`]).
//! - [`recorder`]: [`MetricsRecorder`], fed frame by frame (its per-frame errors: `errors`).
//! - [`digest`]: the trajectory digest ([`TrajectoryDigest`]).

pub mod digest;
mod errors;
pub mod recorder;
pub mod report;
pub mod summary;

pub use digest::TrajectoryDigest;
pub use recorder::{FrameRecord, MetricsRecorder, attribute_detections};
pub use report::{
    Incident, IncidentAction, IncidentKind, Scheduling, StageScheduling, StageTiming, Timing,
};
pub use summary::{
    Actuation, ComputeCost, Detection, Effort, FINAL_STATE_FIELDS, FaultReport, InjectionRecord,
    Smoothness, Summary, TOUCHDOWNS_LISTED, Touchdown, Tracking, WorldSummary,
};

/// Tilt beyond which the vehicle counts as crashed where the ground holds nothing up, rad
/// (60°).
pub const CRASH_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// Tilt beyond which a vehicle in the air counts as crashed where the ground holds it up,
/// rad (90°: upside down, it can no longer hold its height).
pub const CRASH_TILT_IN_AIR_RAD: f64 = std::f64::consts::FRAC_PI_2;
/// How far below the ground plane z = 0 the vehicle may dip before it counts as crashed, m.
pub const GROUND_TOLERANCE_M: f64 = 0.1;

/// True when the vehicle has crashed in a world whose ground holds nothing up (see the
/// module doc).
pub fn is_crashed(altitude_m: f64, tilt_rad: f64) -> bool {
    !(altitude_m.is_finite() && tilt_rad.is_finite())
        || altitude_m < -GROUND_TOLERANCE_M
        || tilt_rad > CRASH_TILT_RAD
}

/// How the vehicle meets a ground that holds it up, for [`is_crashed_over_ground`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GroundContact {
    /// No foot on the ground.
    InAir,
    /// Some foot on the ground while the vehicle sinks at `sink_m_s` (positive down).
    Touching {
        /// Vertical speed, positive downwards, m/s.
        sink_m_s: f64,
    },
}

/// True when the vehicle has crashed in a world whose ground holds it up (see the module
/// doc): in the air only a tilt past [`CRASH_TILT_IN_AIR_RAD`]; on the ground a touch
/// faster than `touchdown_speed_max_m_s` or tilted past `strike_tilt_rad`.
pub fn is_crashed_over_ground(
    altitude_m: f64,
    tilt_rad: f64,
    contact: GroundContact,
    touchdown_speed_max_m_s: f64,
    strike_tilt_rad: f64,
) -> bool {
    if !(altitude_m.is_finite() && tilt_rad.is_finite()) || altitude_m < -GROUND_TOLERANCE_M {
        return true;
    }
    match contact {
        GroundContact::InAir => tilt_rad > CRASH_TILT_IN_AIR_RAD,
        GroundContact::Touching { sink_m_s } => {
            sink_m_s.is_nan() || sink_m_s > touchdown_speed_max_m_s || tilt_rad > strike_tilt_rad
        }
    }
}

/// ‖a − b‖: the tracking error of a position against its reference, m.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::{FailureMode, Scenario};
    use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

    fn scenario(faults: &str) -> Scenario {
        Scenario::from_toml_str(&format!(
            "name = \"m\"\nduration_s = 30.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 1.0]\n{faults}"
        ))
        .unwrap()
    }

    /// Feeds a recorder an error profile e(k) along x.
    fn run(s: &Scenario, error_at: impl Fn(f64) -> f64) -> MetricsRecorder {
        let mut m = MetricsRecorder::new(s);
        let zero = [0.0; ROTOR_COUNT];
        for k in 0..s.frames() {
            let t = k as f64 * FRAME_PERIOD_S;
            let p = [error_at(t), 0.0, 1.0];
            m.record(&FrameRecord {
                position_m: &p,
                position_ref_m: &[0.0, 0.0, 1.0],
                thrust_n: -2.0,
                torque_n_m: &[1.0, -1.0, 0.5],
                rotor_cmd_rad_s: &zero,
                rotor_speed_rad_s: &zero,
                motor_torque_n_m: &zero,
                motor_torque_limited: false,
                yaw_rate_rad_s: 0.0,
            });
        }
        m
    }

    #[test]
    fn tracking_ignores_the_settle_time() {
        let s = scenario("");
        let m = run(&s, |t| if t < 5.0 { 3.0 } else { 0.01 });
        let tr = m.tracking();
        assert!((tr.max_error_m - 0.01).abs() < 1e-12);
        assert!((tr.rms_error_m - 0.01).abs() < 1e-12);
    }

    #[test]
    fn effort_integrates_absolute_values() {
        let s = scenario("");
        let e = run(&s, |_| 0.0).effort();
        assert!((e.thrust_n_s - 60.0).abs() < 1e-9);
        assert!((e.roll_n_m_s - 30.0).abs() < 1e-9);
        assert!((e.pitch_n_m_s - 30.0).abs() < 1e-9);
        assert!((e.yaw_n_m_s - 15.0).abs() < 1e-9);
    }

    #[test]
    fn recovery_is_the_last_exit_from_the_band() {
        let s = scenario(
            "[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n[[faults]]\nt_s = 20.0\nmotor = 5\nloss = 1.0\n[metrics]\nrecovery_band_m = 0.05\nrecovery_band_factor = 1.5\n",
        );
        // Fault 1: deviation 0.3 m for 2 s, back to 0.01; fault 2: never recovers.
        let m = run(&s, |t| match t {
            t if (10.0..12.0).contains(&t) => 0.3,
            t if t >= 20.0 => 0.2,
            _ => 0.01,
        });
        let r = m.fault_reports(&crate::flight::Flight::of(&s).faults);
        assert_eq!(r.len(), 2);
        assert!((r[0].max_deviation_m - 0.3).abs() < 1e-12);
        assert!(
            (r[0].recovery_s.unwrap() - 2.0).abs() < 1e-9,
            "{:?}",
            r[0].recovery_s
        );
        assert_eq!(r[0].recovery_band_m, 0.05);
        assert_eq!(r[1].recovery_s, None);
    }

    #[test]
    fn recovery_band_scales_with_the_pre_fault_error() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n");
        let m = run(&s, |t| {
            if (10.0..11.0).contains(&t) {
                0.5
            } else {
                0.075
            }
        });
        let r = m.fault_reports(&crate::flight::Flight::of(&s).faults);
        assert!((r[0].recovery_band_m - 0.15).abs() < 1e-12);
        assert!((r[0].recovery_s.unwrap() - 1.0).abs() < 1e-9);
    }

    /// Proves the band follows the fault's own excursion: from a 1 mm pre-fault error, a
    /// 0.2 m peak sets the band at 1 mm + 10 % × 0.199 m = 20.9 mm; 30 mm one second later is
    /// still outside it, 1 mm after two seconds is back in.
    #[test]
    fn recovery_band_follows_the_faults_own_peak() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n");
        let m = run(&s, |t| match t {
            t if (10.0..11.0).contains(&t) => 0.2,
            t if (11.0..12.0).contains(&t) => 0.03,
            _ => 0.001,
        });
        let r = m.fault_reports(&crate::flight::Flight::of(&s).faults);
        assert!(
            (r[0].recovery_band_m - 0.0209).abs() < 1e-12,
            "{}",
            r[0].recovery_band_m
        );
        assert!((r[0].recovery_s.unwrap() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn a_fault_that_never_disturbs_recovers_in_zero() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 0.1\n");
        let r = run(&s, |_| 0.0).fault_reports(&crate::flight::Flight::of(&s).faults);
        assert_eq!(r[0].recovery_s, Some(0.0));
    }

    /// Proves a decision is attributed only to a fault it can explain — the same motor or its
    /// coaxial partner, detected after the fault began and before the next one — and that a
    /// decision before any fault, one on a noise fault, a second one on an arm whose fault is
    /// already explained and one before its motor's fault began are false alarms.
    #[test]
    fn detections_are_attributed_only_to_faults_they_explain() {
        let s = scenario(
            "[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n[[faults]]\nt_s = 20.0\nmotor = 5\nloss = 1.0\n[[faults]]\nt_s = 25.0\nmotor = 2\nnoise_sigma_rad_s = 40.0\n[[faults]]\nt_s = 30.0\nmotor = 3\nloss = 0.5\n[[faults]]\nt_s = 24.0\nmotor = 7\nloss = 0.5\n",
        );
        let mut r = run(&s, |_| 0.0).fault_reports(&crate::flight::Flight::of(&s).faults);
        let at = |frame: u64, detected: u64, motor: u8| Detection {
            detected_frame: detected,
            loss_estimate: 0.9,
            ..Detection::isolated(frame, motor)
        };
        let detections = [
            at(5_000, 5_000, 3),   // before any fault
            at(10_150, 10_080, 1), // fault 1, right motor, isolated 70 ms after detection
            at(20_050, 20_050, 6), // fault 2, its coaxial partner: a wrong isolation
            at(24_900, 24_800, 7), // fault 3 (24 s, motor 7), its own motor, in its window
            at(26_000, 26_000, 2), // noise is not a loss
            at(29_100, 29_000, 8), // no fault of motor 7 or 8 left: not explained
            at(29_500, 29_500, 4), // fault 5 is motor 3 at 30 s: before it began
        ];
        assert_eq!(attribute_detections(&mut r, &detections), 4);
        assert_eq!(r[0].isolated_motor, Some(1));
        assert!((r[0].detection_delay_s.unwrap() - 0.08).abs() < 1e-9);
        assert!((r[0].isolated_s.unwrap() - 10.15).abs() < 1e-9);
        assert_eq!(r[0].loss_estimate, Some(0.9));
        assert_eq!(r[1].isolated_motor, Some(6));
        // Sorted by time: 10 s motor 1, 20 s motor 5, 24 s motor 7, 25 s noise, 30 s motor 3.
        assert_eq!(r[2].isolated_motor, Some(7));
        assert!((r[2].detection_delay_s.unwrap() - 0.8).abs() < 1e-9);
        assert_eq!(r[3].detected_s, None);
        assert_eq!(
            r[4].detected_s, None,
            "motor 4 at 29.5 s does not explain motor 3 at 30 s"
        );
    }

    /// Proves a withheld decision is reported as the pair, with no isolated motor.
    #[test]
    fn a_withheld_isolation_names_the_pair() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 4\nloss = 1.0\n");
        let mut r = run(&s, |_| 0.0).fault_reports(&crate::flight::Flight::of(&s).faults);
        let d = Detection {
            withheld: true,
            confidence: 0.8,
            ..Detection::isolated(12_000, 3)
        };
        assert_eq!(attribute_detections(&mut r, &[d]), 0);
        assert_eq!(r[0].isolated_motor, None);
        assert_eq!(r[0].withheld_motors, Some([3, 4]));
        assert_eq!(r[0].isolation_confidence, Some(0.8));
    }

    /// Proves a revision belongs to the fault of the decision it revises: the wrong partner
    /// (motor 6 for a loss of motor 5) swapped for the right motor moves `isolated_motor` and
    /// records where it came from and when; a revision to the whole pair marks the pair; a
    /// revision of a decision no fault took is a false alarm.
    #[test]
    fn a_revision_is_attributed_to_the_fault_it_corrects() {
        let s = scenario(
            "[[faults]]\nt_s = 10.0\nmotor = 5\nloss = 1.0\n[[faults]]\nt_s = 20.0\nmotor = 1\nloss = 1.0\n",
        );
        let mut r = run(&s, |_| 0.0).fault_reports(&crate::flight::Flight::of(&s).faults);
        let detections = [
            Detection::isolated(10_100, 6),
            Detection {
                revises: Some(6),
                swapped: true,
                mode_estimate: FailureMode::Effectiveness,
                ..Detection::isolated(10_180, 5)
            },
            Detection::isolated(20_090, 1),
            Detection {
                revises: Some(1),
                ..Detection::isolated(20_300, 2)
            },
            Detection {
                revises: Some(3),
                swapped: true,
                ..Detection::isolated(30_000, 4)
            },
        ];
        assert_eq!(attribute_detections(&mut r, &detections), 1);
        assert_eq!(r[0].isolated_motor, Some(5));
        assert_eq!(r[0].revised_from_motor, Some(6));
        assert!((r[0].revised_s.unwrap() - 10.18).abs() < 1e-9);
        assert!(
            (r[0].isolated_s.unwrap() - 10.1).abs() < 1e-9,
            "the first decision"
        );
        assert!(!r[0].isolated_pair);
        assert_eq!(r[1].isolated_motor, Some(1));
        assert!(r[1].isolated_pair);
        assert_eq!(r[1].revised_from_motor, None);
    }

    #[test]
    fn crash_rule() {
        assert!(!is_crashed(0.0, 0.0));
        assert!(!is_crashed(-0.05, 0.2));
        assert!(is_crashed(-0.2, 0.0));
        assert!(is_crashed(5.0, 1.1));
        assert!(is_crashed(f64::NAN, 0.0));
    }

    #[test]
    fn over_a_ground_the_air_allows_more_tilt_than_the_ground() {
        let crash = |tilt, contact| is_crashed_over_ground(1.0, tilt, contact, 2.0, 0.5);
        let touching = |sink_m_s| GroundContact::Touching { sink_m_s };
        assert!(!crash(1.2, GroundContact::InAir), "70° in the air flies on");
        assert!(crash(1.6, GroundContact::InAir), "past 90° in the air");
        assert!(!crash(0.4, touching(1.9)));
        assert!(crash(0.6, touching(0.0)), "a tilted touch strikes");
        assert!(crash(0.0, touching(2.1)), "a fast touch");
        assert!(crash(0.0, touching(f64::NAN)));
        assert!(is_crashed_over_ground(
            -0.2,
            0.0,
            GroundContact::InAir,
            2.0,
            0.5
        ));
        assert!(is_crashed_over_ground(
            f64::NAN,
            0.0,
            GroundContact::InAir,
            2.0,
            0.5
        ));
    }

    #[test]
    fn digest_changes_with_a_single_bit() {
        let mut a = TrajectoryDigest::default();
        let mut b = TrajectoryDigest::default();
        a.update(&[1.0, 2.0]);
        b.update(&[1.0, f64::from_bits(2.0f64.to_bits() + 1)]);
        assert_ne!(a.hex(), b.hex());
        let mut c = TrajectoryDigest::default();
        c.update(&[1.0, 2.0]);
        assert_eq!(a.hex(), c.hex());
    }
}
