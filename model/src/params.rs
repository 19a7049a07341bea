//! Vehicle parameters (`docs/vehicle.md`) and the rotor geometry (`docs/paper-errata.md` §1).
//!
//! The rotor numbering is chosen so that the paper's Table II (residual signs per failed motor)
//! holds: coaxial pairs are (1,2), (3,4), (5,6), (7,8); the body frame is x forward, y left,
//! z up; the arms are at −45° (motors 1, 2), −135° (3, 4), +135° (5, 6) and +45° (7, 8).

use serde::{Deserialize, Serialize};

use crate::ROTOR_COUNT;

/// Physical parameters of the vehicle. Every field can be overridden from a scenario's
/// `[vehicle]` table; omitted fields keep the reference values of `docs/vehicle.md`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VehicleParams {
    /// Total mass, kg. Default 2.0.
    pub mass_kg: f64,
    /// Gravitational acceleration, m/s². Default 9.81.
    pub gravity_m_s2: f64,
    /// Distance from the centre to each rotor axis, m. Default 0.275.
    pub arm_length_m: f64,
    /// Principal moments of inertia (Ixx, Iyy, Izz), kg·m². Default (0.029, 0.029, 0.055).
    pub inertia_kg_m2: [f64; 3],
    /// Thrust coefficient Kf: thrust = Kf·ω², N/(rad/s)². Default 5.84e-6.
    pub thrust_coefficient_n_s2_rad2: f64,
    /// Drag-torque coefficient Kt: reaction torque = Kt·ω², N·m/(rad/s)². Default 9.4e-8.
    pub drag_coefficient_n_m_s2_rad2: f64,
    /// Lowest rotor speed a motor can hold, rad/s. Default 0.
    pub rotor_speed_min_rad_s: f64,
    /// Highest rotor speed, rad/s. Default 1100.
    pub rotor_speed_max_rad_s: f64,
    /// First-order motor time constant while speeding up, s. Default 0.0125.
    pub motor_time_constant_up_s: f64,
    /// First-order motor time constant while slowing down, s. Default 0.025.
    pub motor_time_constant_down_s: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 2.0,
            gravity_m_s2: 9.81,
            arm_length_m: 0.275,
            inertia_kg_m2: [0.029, 0.029, 0.055],
            thrust_coefficient_n_s2_rad2: 5.84e-6,
            drag_coefficient_n_m_s2_rad2: 9.4e-8,
            rotor_speed_min_rad_s: 0.0,
            rotor_speed_max_rad_s: 1100.0,
            motor_time_constant_up_s: 0.0125,
            motor_time_constant_down_s: 0.025,
        }
    }
}

/// Spin direction of a rotor seen from above (looking down the body −z axis).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Spin {
    /// Counter-clockwise seen from above: its drag torque on the body is negative about z.
    CounterClockwise,
    /// Clockwise seen from above: its drag torque on the body is positive about z.
    Clockwise,
}

impl Spin {
    /// Sign of the reaction (drag) torque this rotor applies to the body about body z.
    pub fn yaw_torque_sign(self) -> f64 {
        match self {
            Spin::CounterClockwise => -1.0,
            Spin::Clockwise => 1.0,
        }
    }
}

/// Where a rotor sits and which way it spins.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Motor number, 1..=8.
    pub number: u8,
    /// Direction of its arm from the body x axis, rad (positive towards +y).
    pub arm_angle_rad: f64,
    /// Spin direction.
    pub spin: Spin,
}

/// The eight rotors in motor-number order. Pairs on one arm spin opposite ways.
pub const ROTORS: [Rotor; ROTOR_COUNT] = {
    use Spin::{Clockwise as Cw, CounterClockwise as Ccw};
    use core::f64::consts::FRAC_PI_4;
    [
        Rotor {
            number: 1,
            arm_angle_rad: -FRAC_PI_4,
            spin: Ccw,
        },
        Rotor {
            number: 2,
            arm_angle_rad: -FRAC_PI_4,
            spin: Cw,
        },
        Rotor {
            number: 3,
            arm_angle_rad: -3.0 * FRAC_PI_4,
            spin: Cw,
        },
        Rotor {
            number: 4,
            arm_angle_rad: -3.0 * FRAC_PI_4,
            spin: Ccw,
        },
        Rotor {
            number: 5,
            arm_angle_rad: 3.0 * FRAC_PI_4,
            spin: Ccw,
        },
        Rotor {
            number: 6,
            arm_angle_rad: 3.0 * FRAC_PI_4,
            spin: Cw,
        },
        Rotor {
            number: 7,
            arm_angle_rad: FRAC_PI_4,
            spin: Cw,
        },
        Rotor {
            number: 8,
            arm_angle_rad: FRAC_PI_4,
            spin: Ccw,
        },
    ]
};

impl VehicleParams {
    /// Position of rotor `index` (0-based) in the body x–y plane, m.
    pub fn rotor_position_m(&self, index: usize) -> [f64; 2] {
        let a = ROTORS[index].arm_angle_rad;
        [self.arm_length_m * a.cos(), self.arm_length_m * a.sin()]
    }

    /// Rotor speed at which all eight rotors together hold the vehicle in hover, rad/s.
    pub fn hover_rotor_speed_rad_s(&self, healthy_rotors: usize) -> f64 {
        (self.mass_kg * self.gravity_m_s2
            / (healthy_rotors as f64 * self.thrust_coefficient_n_s2_rad2))
            .sqrt()
    }

    /// Checks that every parameter is physically meaningful: each within its bound
    /// ([`crate::bounds::vehicle`]), the lowest rotor speed below the highest, and enough
    /// thrust to hover. Returns the offending field name and the problem.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        use crate::bounds::vehicle as b;
        let checks = [
            ("mass_kg", self.mass_kg, b::MASS_KG),
            ("gravity_m_s2", self.gravity_m_s2, b::GRAVITY_M_S2),
            ("arm_length_m", self.arm_length_m, b::ARM_LENGTH_M),
            ("inertia_kg_m2[0]", self.inertia_kg_m2[0], b::INERTIA_KG_M2),
            ("inertia_kg_m2[1]", self.inertia_kg_m2[1], b::INERTIA_KG_M2),
            ("inertia_kg_m2[2]", self.inertia_kg_m2[2], b::INERTIA_KG_M2),
            (
                "thrust_coefficient_n_s2_rad2",
                self.thrust_coefficient_n_s2_rad2,
                b::THRUST_COEFFICIENT,
            ),
            (
                "drag_coefficient_n_m_s2_rad2",
                self.drag_coefficient_n_m_s2_rad2,
                b::DRAG_COEFFICIENT,
            ),
            (
                "rotor_speed_max_rad_s",
                self.rotor_speed_max_rad_s,
                b::ROTOR_SPEED_MAX_RAD_S,
            ),
            (
                "rotor_speed_min_rad_s",
                self.rotor_speed_min_rad_s,
                b::ROTOR_SPEED_MIN_RAD_S,
            ),
            (
                "motor_time_constant_up_s",
                self.motor_time_constant_up_s,
                b::MOTOR_TIME_CONSTANT_S,
            ),
            (
                "motor_time_constant_down_s",
                self.motor_time_constant_down_s,
                b::MOTOR_TIME_CONSTANT_S,
            ),
        ];
        for (name, value, bound) in checks {
            bound.check(value).map_err(|problem| (name, problem))?;
        }
        if self.rotor_speed_min_rad_s >= self.rotor_speed_max_rad_s {
            return Err((
                "rotor_speed_min_rad_s",
                format!(
                    "must be below rotor_speed_max_rad_s ({}), got {}",
                    self.rotor_speed_max_rad_s, self.rotor_speed_min_rad_s
                ),
            ));
        }
        let max_thrust =
            8.0 * self.thrust_coefficient_n_s2_rad2 * self.rotor_speed_max_rad_s.powi(2);
        if max_thrust <= self.mass_kg * self.gravity_m_s2 {
            return Err((
                "rotor_speed_max_rad_s",
                format!(
                    "eight rotors at full speed give {max_thrust:.2} N, not enough to hover \
                     {:.2} N",
                    self.mass_kg * self.gravity_m_s2
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hover_speed_matches_design_table() {
        let p = VehicleParams::default();
        assert!((p.hover_rotor_speed_rad_s(8) - 648.0).abs() < 1.0);
        assert!((p.hover_rotor_speed_rad_s(4) - 916.0).abs() < 1.0);
    }

    #[test]
    fn coaxial_partners_share_an_arm_and_spin_opposite() {
        for pair in ROTORS.chunks(2) {
            assert_eq!(pair[0].arm_angle_rad, pair[1].arm_angle_rad);
            assert_ne!(pair[0].spin, pair[1].spin);
        }
    }

    #[test]
    fn default_parameters_are_valid_and_bad_ones_are_named() {
        assert_eq!(VehicleParams::default().validate(), Ok(()));
        let bad = VehicleParams {
            mass_kg: -1.0,
            ..Default::default()
        };
        assert_eq!(bad.validate().map_err(|e| e.0), Err("mass_kg"));
        let huge = VehicleParams {
            inertia_kg_m2: [0.029, 1e300, 0.055],
            ..Default::default()
        };
        let (field, problem) = huge.validate().unwrap_err();
        assert_eq!(field, "inertia_kg_m2[1]");
        assert!(
            problem.contains("1e-5..=100 kg·m²") && problem.contains("1e300"),
            "{problem}"
        );
        let stiff = VehicleParams {
            motor_time_constant_up_s: 1e-4,
            ..Default::default()
        };
        assert_eq!(
            stiff.validate().map_err(|e| e.0),
            Err("motor_time_constant_up_s")
        );
        let weak = VehicleParams {
            rotor_speed_max_rad_s: 300.0,
            ..Default::default()
        };
        assert_eq!(
            weak.validate().map_err(|e| e.0),
            Err("rotor_speed_max_rad_s")
        );
    }
}
