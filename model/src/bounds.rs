//! Allowed ranges of the numbers a scenario gives: [`Bound`], and the bounds of the vehicle
//! ([`vehicle`]) and of the reference trajectories ([`trajectory`]). The scenario's other
//! sections keep theirs in `shared_types::scenario::bounds`; `docs/scenarios.md` lists them all.
//!
//! A bound is a physical sanity range, not a tuning limit: wide enough for any vehicle and
//! flight this stack models, narrow enough that a typo (`1e308`, a hover point 1e300 m away)
//! is refused before anything flies.

/// A closed range `lo..=hi` (or `lo < value <= hi` when `lo_open`) with its unit. NaN and the
/// infinities are never within.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Lowest value.
    pub lo: f64,
    /// Highest value.
    pub hi: f64,
    /// True when `lo` itself is excluded.
    pub lo_open: bool,
    /// The unit, as written after the range (`m`, `rad/s`; empty for a plain number).
    pub unit: &'static str,
}

impl Bound {
    /// `lo..=hi`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_open: false,
            unit,
        }
    }

    /// `lo < value <= hi`.
    pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self {
            lo,
            hi,
            lo_open: true,
            unit,
        }
    }

    /// True when `v` is finite and within the range.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite()
            && (if self.lo_open {
                v > self.lo
            } else {
                v >= self.lo
            })
            && v <= self.hi
    }

    /// The range as the docs and the messages write it: `0..=10 m`, `> 0 and <= 100 kg`.
    pub fn describe(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        if self.lo_open {
            format!("> {} and <= {}{unit}", show(self.lo), show(self.hi))
        } else {
            format!("{}..={}{unit}", show(self.lo), show(self.hi))
        }
    }

    /// `Ok` when `v` is within; else the problem (`must be within 0..=10 m, got 1e308`).
    pub fn check(&self, v: f64) -> Result<(), String> {
        if self.contains(v) {
            Ok(())
        } else {
            Err(format!(
                "must be within {}, got {}",
                self.describe(),
                show(v)
            ))
        }
    }

    /// [`Bound::check`] for an integer (the message shows it exactly).
    pub fn check_int(&self, v: u64) -> Result<(), String> {
        // Integers up to 2^53 convert exactly; larger ones are far outside every bound.
        if self.contains(v as f64) {
            Ok(())
        } else {
            Err(format!("must be within {}, got {v}", self.describe()))
        }
    }
}

/// `v` as a message shows it: plainly when of ordinary size, else in scientific notation
/// (`1e308`, not 309 digits).
pub fn show(v: f64) -> String {
    if v == 0.0 || !v.is_finite() || (1e-3..1e9).contains(&v.abs()) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Bounds of the nominal vehicle (`[vehicle]`).
pub mod vehicle {
    use super::Bound;

    /// Total mass: from a small racer to a heavy-lift octorotor.
    pub const MASS_KG: Bound = Bound::closed(0.1, 100.0, "kg");
    /// Gravity: the Moon (1.62) to beyond Jupiter (24.8).
    pub const GRAVITY_M_S2: Bound = Bound::closed(1.0, 30.0, "m/s²");
    /// Arm length.
    pub const ARM_LENGTH_M: Bound = Bound::closed(0.05, 5.0, "m");
    /// Each principal moment of inertia.
    pub const INERTIA_KG_M2: Bound = Bound::closed(1e-5, 100.0, "kg·m²");
    /// Thrust coefficient Kf (reference 5.84e-6).
    pub const THRUST_COEFFICIENT: Bound = Bound::closed(1e-8, 1e-3, "N/(rad/s)²");
    /// Drag-torque coefficient Kt (reference 9.4e-8).
    pub const DRAG_COEFFICIENT: Bound = Bound::closed(1e-10, 1e-4, "N·m/(rad/s)²");
    /// Lowest rotor speed (and below the highest).
    pub const ROTOR_SPEED_MIN_RAD_S: Bound = Bound::closed(0.0, 10_000.0, "rad/s");
    /// Highest rotor speed (reference 1100).
    pub const ROTOR_SPEED_MAX_RAD_S: Bound = Bound::closed(10.0, 10_000.0, "rad/s");
    /// Motor time constants: at least two frames (the 1 ms RK4 step stays stable), at most 1 s.
    pub const MOTOR_TIME_CONSTANT_S: Bound = Bound::closed(0.002, 1.0, "s");
}

/// Bounds of the reference trajectories (`[trajectory]`).
pub mod trajectory {
    use super::Bound;

    /// A horizontal coordinate (hover point x, y; helix centre): within ±10 km of the origin.
    pub const HORIZONTAL_M: Bound = Bound::closed(-10_000.0, 10_000.0, "m");
    /// An altitude (hover point z; the helix's top, climb rate × duration): 0 to 10 km.
    pub const ALTITUDE_M: Bound = Bound::closed(0.0, 10_000.0, "m");
    /// Helix radius.
    pub const RADIUS_M: Bound = Bound::closed(0.0, 1_000.0, "m");
    /// Helix angular rate around its centre (either sense).
    pub const ANGULAR_RATE_RAD_S: Bound = Bound::closed(-2.0, 2.0, "rad/s");
    /// Helix tangential speed, radius × |angular rate|.
    pub const TANGENTIAL_SPEED_M_S: Bound = Bound::closed(0.0, 50.0, "m/s");
    /// Helix climb rate.
    pub const CLIMB_RATE_M_S: Bound = Bound::closed(0.0, 10.0, "m/s");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bound_refuses_what_is_outside_and_every_non_finite_value() {
        let b = Bound::closed(0.0, 10.0, "m");
        assert!(b.contains(0.0) && b.contains(10.0) && b.contains(5.0));
        for v in [
            -1e-9,
            10.000001,
            1e308,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ] {
            assert!(!b.contains(v), "{v}");
        }
        assert_eq!(
            b.check(1e308).unwrap_err(),
            "must be within 0..=10 m, got 1e308"
        );
        let open = Bound::above(0.0, 1.0, "");
        assert!(!open.contains(0.0) && open.contains(1e-300) && open.contains(1.0));
        assert_eq!(open.describe(), "> 0 and <= 1");
        assert_eq!(show(12.5), "12.5");
        assert_eq!(show(-1e300), "-1e300");
        assert_eq!(show(f64::NAN), "NaN");
        assert!(
            b.check_int(u64::MAX)
                .unwrap_err()
                .ends_with("18446744073709551615")
        );
        assert!(b.check_int(10).is_ok());
    }
}
