//! Anti-windup from the allocator's report: an inner axis's integrator holds while the
//! allocator says the axis is saturated in the direction the integrator would push it
//! (conditional integration, as PX4's rate controller does from its allocator's saturation
//! status).
//!
//! The allocator reports, with every motor command, which axes (thrust, roll, pitch, yaw) the
//! commands fall short of (`shared_types::messages::saturation`); the controller reads the
//! previous frame's command ([`crate::FlightController::note_applied`]) and hands each axis
//! its [`AxisSaturation`]. Integrating *away* from the limit is always allowed, so a wound
//! integrator unwinds as soon as the error turns.

use shared_types::messages::saturation;

/// What the allocator reported of one axis in the last frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum AxisSaturation {
    /// The demand was met.
    #[default]
    Clear,
    /// The commands made less than a demand above them.
    High,
    /// The commands made more than a demand below them.
    Low,
    /// Hold whatever the direction: the vehicle still stands on its gear
    /// ([`crate::takeoff`]), where an integrator would only learn the ground's push.
    Held,
}

impl AxisSaturation {
    /// Axis `axis` (0 thrust, 1 roll, 2 pitch, 3 yaw) of a `saturated_mask`.
    pub fn of(mask: u8, axis: usize) -> Self {
        if mask & saturation::high(axis) != 0 {
            Self::High
        } else if mask & saturation::low(axis) != 0 {
            Self::Low
        } else {
            Self::Clear
        }
    }

    /// True when an integrator change of `increment` (in the direction it moves the demand)
    /// pushes further into the limit, so the integrator must hold.
    pub fn holds(self, increment: f64) -> bool {
        match self {
            Self::Clear => false,
            Self::High => increment > 0.0,
            Self::Low => increment < 0.0,
            Self::Held => true,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_axis_holds_only_towards_its_limit() {
        let m = saturation::high(3) | saturation::low(0);
        assert_eq!(AxisSaturation::of(m, 3), AxisSaturation::High);
        assert_eq!(AxisSaturation::of(m, 0), AxisSaturation::Low);
        assert_eq!(AxisSaturation::of(m, 1), AxisSaturation::Clear);
        assert!(AxisSaturation::High.holds(0.1) && !AxisSaturation::High.holds(-0.1));
        assert!(AxisSaturation::Low.holds(-0.1) && !AxisSaturation::Low.holds(0.1));
        assert!(!AxisSaturation::Clear.holds(1.0) && !AxisSaturation::Clear.holds(-1.0));
        assert!(AxisSaturation::Held.holds(1.0) && AxisSaturation::Held.holds(-1.0));
    }
}
