//! The take-off phase of a flight that starts standing on its landing gear.
//!
//! On the ground the feet hold the vehicle: a tilt reference only pivots it about a foot and
//! an integrator only learns the ground's push (friction holds the yaw, the gear holds the
//! height), which the vehicle then carries into the air as a wound-up demand. So, as flight
//! stacks do before their land detector reports "airborne", a controller that starts landed
//! asks for a level attitude, ignores the horizontal error and holds every integrator
//! (position and inner loop) while its altitude loop lifts it. The phase ends when the gear
//! is unloaded — the collective thrust asked for in the frame before reaches the nominal
//! weight — or the measured altitude has risen [`LIFTOFF_HEIGHT_M`] above where it stood at
//! the first frame (the estimator's offset at that moment cancels), and never comes back.
//! From then on the horizontal velocity is damped at once (a vehicle light on its feet in a
//! 5 m/s wind otherwise slides a metre in a second), but the position error comes in with the
//! height: the reference has moved on (the helix starts at 0.25 m/s) and a full tilt this close
//! to the ground puts a foot back on it (a foot 0.2 m out drops 7 cm at 20° of tilt), so the
//! position terms are scaled from 0 at [`LIFTOFF_HEIGHT_M`] to 1 at [`CLEAR_HEIGHT_M`] above
//! the start ([`Takeoff::authority`], never decreasing) and the position integral holds until
//! then, as a flight stack climbs to a clearance height before it navigates. A flight that
//! starts in the air, or in a world whose ground holds nothing up, has no take-off phase.

/// Rise of the measured altitude above its first value that ends the take-off phase, m: a
/// gear's stroke is about 1 cm, and the fused position's error drifts by about 1 cm over half
/// a second (docs/world.md).
pub const LIFTOFF_HEIGHT_M: f64 = 0.05;

/// Height above the start at which the horizontal loop has its full authority, m: the gear
/// clears the ground at the position loop's tilt limit (0.35 rad) with the fused altitude's
/// error (2 cm) to spare.
pub const CLEAR_HEIGHT_M: f64 = 0.25;

/// Where the flight is in its take-off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Takeoff {
    /// In the air (or never on the ground).
    Airborne,
    /// Lifted off; the horizontal loop is coming in.
    Climbing {
        /// The measured altitude at the first frame, m.
        start_z_m: f64,
        /// The horizontal loop's authority so far, 0..1.
        authority: f64,
    },
    /// On the gear; the measured altitude of the first frame once seen.
    Landed {
        /// The measured altitude at the first frame, m.
        start_z_m: Option<f64>,
    },
}

impl Takeoff {
    /// The phase at the first frame: `landed` when the flight starts on its gear.
    pub fn starting(landed: bool) -> Self {
        if landed {
            Self::Landed { start_z_m: None }
        } else {
            Self::Airborne
        }
    }

    /// Takes the frame's measured altitude and whether the gear was unloaded in the frame
    /// before (`unloaded`: the thrust asked for reached the weight) and tells how much of its
    /// position terms the horizontal loop may give: 0 while the vehicle stands on its gear,
    /// then rising linearly with the height from [`LIFTOFF_HEIGHT_M`] to [`CLEAR_HEIGHT_M`]
    /// above the start (never falling back), 1 in the air. A non-finite altitude changes
    /// nothing.
    pub fn authority(&mut self, measured_z_m: f64, unloaded: bool) -> f64 {
        let (start_z_m, before) = match *self {
            Self::Airborne => return 1.0,
            Self::Landed { start_z_m: None } => {
                if measured_z_m.is_finite() {
                    *self = Self::Landed {
                        start_z_m: Some(measured_z_m),
                    };
                }
                return 0.0;
            }
            Self::Landed {
                start_z_m: Some(z0),
            } => {
                let risen = measured_z_m - z0 > LIFTOFF_HEIGHT_M;
                if !(risen || unloaded) {
                    return 0.0;
                }
                (z0, 0.0)
            }
            Self::Climbing {
                start_z_m,
                authority,
            } => (start_z_m, authority),
        };
        let rise =
            (measured_z_m - start_z_m - LIFTOFF_HEIGHT_M) / (CLEAR_HEIGHT_M - LIFTOFF_HEIGHT_M);
        let authority = if rise.is_finite() {
            rise.clamp(0.0, 1.0).max(before)
        } else {
            before
        };
        *self = if authority >= 1.0 {
            Self::Airborne
        } else {
            Self::Climbing {
                start_z_m,
                authority,
            }
        };
        authority
    }

    /// True while the vehicle stands on its gear.
    pub fn is_landed(self) -> bool {
        matches!(self, Self::Landed { .. })
    }

    /// The phase as three finite numbers for a checkpoint: (0 airborne, 1 landed before the
    /// first altitude, 2 landed, 3 climbing; the start altitude; the authority).
    pub fn to_parts(self) -> (u64, f64, f64) {
        match self {
            Self::Airborne => (0, 0.0, 1.0),
            Self::Landed { start_z_m: None } => (1, 0.0, 0.0),
            Self::Landed {
                start_z_m: Some(z0),
            } => (2, z0, 0.0),
            Self::Climbing {
                start_z_m,
                authority,
            } => (3, start_z_m, authority),
        }
    }

    /// The phase of [`Self::to_parts`] (an unknown kind: airborne).
    pub fn from_parts(kind: u64, start_z_m: f64, authority: f64) -> Self {
        match kind {
            1 => Self::Landed { start_z_m: None },
            2 => Self::Landed {
                start_z_m: Some(start_z_m),
            },
            3 => Self::Climbing {
                start_z_m,
                authority,
            },
            _ => Self::Airborne,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_horizontal_loop_comes_in_with_the_height_above_the_start_and_stays() {
        let mut t = Takeoff::starting(true);
        // An estimator offset of 3 cm at the start does not end the phase.
        assert_eq!(t.authority(0.03, false), 0.0);
        assert_eq!(t.authority(0.03 + LIFTOFF_HEIGHT_M - 1e-3, false), 0.0);
        assert!(t.is_landed());
        assert_eq!(t.authority(0.03 + LIFTOFF_HEIGHT_M, false), 0.0);
        let mid = 0.03 + (LIFTOFF_HEIGHT_M + CLEAR_HEIGHT_M) / 2.0;
        let half = t.authority(mid, false);
        assert!((half - 0.5).abs() < 1e-12, "{half}");
        assert!(!t.is_landed());
        assert_eq!(
            t.authority(0.03, false),
            half,
            "a dip does not take authority back"
        );
        assert_eq!(t.authority(f64::NAN, false), half);
        assert_eq!(t.authority(0.03 + CLEAR_HEIGHT_M, false), 1.0);
        assert_eq!(t, Takeoff::Airborne);
        assert_eq!(t.authority(0.0, false), 1.0);
    }

    #[test]
    fn an_unloaded_gear_ends_the_phase_before_the_altitude_rises() {
        let mut t = Takeoff::starting(true);
        assert_eq!(t.authority(0.0, false), 0.0);
        assert_eq!(
            t.authority(0.001, true),
            0.0,
            "position terms wait for the height"
        );
        assert!(!t.is_landed(), "but the vehicle is off its gear");
        assert_eq!(t.authority(0.001, false), 0.0);
        assert!(!t.is_landed(), "and stays so");
    }

    #[test]
    fn a_flight_in_the_air_has_no_phase_and_a_nan_neither_starts_nor_ends_it() {
        let mut t = Takeoff::starting(false);
        assert_eq!(t.authority(0.0, false), 1.0);
        let mut t = Takeoff::starting(true);
        assert_eq!(t.authority(f64::NAN, false), 0.0);
        assert_eq!(t, Takeoff::Landed { start_z_m: None });
        assert_eq!(t.authority(0.0, false), 0.0);
        assert_eq!(t.authority(f64::NAN, false), 0.0);
        assert_eq!(t.authority(0.01, false), 0.0);
        assert!(t.is_landed());
    }

    #[test]
    fn the_parts_round_trip() {
        for t in [
            Takeoff::Airborne,
            Takeoff::Landed { start_z_m: None },
            Takeoff::Landed {
                start_z_m: Some(0.02),
            },
            Takeoff::Climbing {
                start_z_m: 0.01,
                authority: 0.25,
            },
        ] {
            let (a, b, c) = t.to_parts();
            assert!(
                b.is_finite() && c.is_finite(),
                "a checkpoint takes finite words"
            );
            assert_eq!(Takeoff::from_parts(a, b, c), t);
        }
    }
}
