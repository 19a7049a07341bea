//! References: the paper's helix (eq. 23) and hover-at-point — the trajectory a scenario names
//! ([`TrajectorySpec`], its `[trajectory]` table) and the reference it gives at each instant.

use serde::{Deserialize, Serialize};

/// The reference the vehicle follows. The vehicle starts at rest on the reference's point at
/// t = 0, with every rotor at hover speed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// The paper's helix, eq. (23): x = r·cos(ωt) + cx, y = r·sin(ωt) + cy, z = climb·t.
    Helix {
        /// Radius r, m. Default 5.
        #[serde(default = "default_helix_radius_m")]
        radius_m: f64,
        /// Centre (cx, cy), m. Default (7.5, 7.5).
        #[serde(default = "default_helix_center_m")]
        center_m: [f64; 2],
        /// Angular rate ω around the centre, rad/s. Default 0.05.
        #[serde(default = "default_helix_rate_rad_s")]
        angular_rate_rad_s: f64,
        /// Climb rate, m/s. Default 0.1.
        #[serde(default = "default_helix_climb_m_s")]
        climb_rate_m_s: f64,
    },
    /// Hold a fixed point.
    Hover {
        /// The point to hold, m (z up).
        position_m: [f64; 3],
    },
}

fn default_helix_radius_m() -> f64 {
    5.0
}
fn default_helix_center_m() -> [f64; 2] {
    [7.5, 7.5]
}
fn default_helix_rate_rad_s() -> f64 {
    0.05
}
fn default_helix_climb_m_s() -> f64 {
    0.1
}

impl TrajectorySpec {
    /// Checks every value against its bound ([`crate::bounds::trajectory`]): a hover point
    /// within ±10 km horizontally and 0..=10 km up, a helix centre within ±10 km, a bounded
    /// radius, angular rate, tangential speed and climb rate. The error is the field
    /// (`radius_m`, `position_m[2]`) and the problem. The helix's top (climb rate × duration)
    /// is checked by the scenario, which knows the duration ([`Self::top_altitude_m`]).
    pub fn validate(&self) -> Result<(), (String, String)> {
        use crate::bounds::trajectory as b;
        let check = |field: &str, v: f64, bound: crate::bounds::Bound| {
            bound
                .check(v)
                .map_err(|problem| (field.to_string(), problem))
        };
        match *self {
            TrajectorySpec::Helix {
                radius_m,
                center_m,
                angular_rate_rad_s,
                climb_rate_m_s,
            } => {
                check("radius_m", radius_m, b::RADIUS_M)?;
                check("center_m[0]", center_m[0], b::HORIZONTAL_M)?;
                check("center_m[1]", center_m[1], b::HORIZONTAL_M)?;
                check(
                    "angular_rate_rad_s",
                    angular_rate_rad_s,
                    b::ANGULAR_RATE_RAD_S,
                )?;
                let speed = radius_m * angular_rate_rad_s.abs();
                b::TANGENTIAL_SPEED_M_S.check(speed).map_err(|p| {
                    (
                        "angular_rate_rad_s".to_string(),
                        format!(
                            "gives a tangential speed radius_m × |angular_rate_rad_s| that {p}"
                        ),
                    )
                })?;
                if climb_rate_m_s < 0.0 {
                    return Err((
                        "climb_rate_m_s".to_string(),
                        format!(
                            "must be >= 0 (the helix starts on the ground), got {climb_rate_m_s}"
                        ),
                    ));
                }
                check("climb_rate_m_s", climb_rate_m_s, b::CLIMB_RATE_M_S)?;
            }
            TrajectorySpec::Hover { position_m } => {
                check("position_m[0]", position_m[0], b::HORIZONTAL_M)?;
                check("position_m[1]", position_m[1], b::HORIZONTAL_M)?;
                if position_m[2] < 0.0 {
                    return Err((
                        "position_m[2]".to_string(),
                        format!("is below the ground (z up), got {}", position_m[2]),
                    ));
                }
                check("position_m[2]", position_m[2], b::ALTITUDE_M)?;
            }
        }
        Ok(())
    }

    /// The highest the reference climbs in `duration_s`, m (the helix climbs all along; a
    /// hover point stays where it is).
    pub fn top_altitude_m(&self, duration_s: f64) -> f64 {
        match *self {
            TrajectorySpec::Helix { climb_rate_m_s, .. } => climb_rate_m_s * duration_s,
            TrajectorySpec::Hover { position_m } => position_m[2],
        }
    }

    /// The paper's helix with its parameters of eq. (23).
    pub fn paper_helix() -> Self {
        TrajectorySpec::Helix {
            radius_m: default_helix_radius_m(),
            center_m: default_helix_center_m(),
            angular_rate_rad_s: default_helix_rate_rad_s(),
            climb_rate_m_s: default_helix_climb_m_s(),
        }
    }
}

/// The reference at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// Position, m.
    pub position_m: [f64; 3],
    /// Velocity, m/s.
    pub velocity_m_s: [f64; 3],
    /// Acceleration (the feed-forward), m/s².
    pub acceleration_m_s2: [f64; 3],
    /// Yaw, rad.
    pub yaw_rad: f64,
}

/// A reference generator: a pure function of simulation time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trajectory(TrajectorySpec);

impl Trajectory {
    /// The generator for a scenario's trajectory.
    pub fn new(spec: TrajectorySpec) -> Self {
        Self(spec)
    }

    /// The reference at `t_s`.
    pub fn at(&self, t_s: f64) -> Reference {
        match self.0 {
            TrajectorySpec::Helix {
                radius_m: r,
                center_m: c,
                angular_rate_rad_s: w,
                climb_rate_m_s,
            } => {
                let (s, co) = (w * t_s).sin_cos();
                Reference {
                    position_m: [r * co + c[0], r * s + c[1], climb_rate_m_s * t_s],
                    velocity_m_s: [-r * w * s, r * w * co, climb_rate_m_s],
                    acceleration_m_s2: [-r * w * w * co, -r * w * w * s, 0.0],
                    yaw_rad: 0.0,
                }
            }
            TrajectorySpec::Hover { position_m } => Reference {
                position_m,
                velocity_m_s: [0.0; 3],
                acceleration_m_s2: [0.0; 3],
                yaw_rad: 0.0,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn far_away_or_absurd_references_are_refused_with_the_field() {
        let hover = |p: [f64; 3]| TrajectorySpec::Hover { position_m: p }.validate();
        assert!(hover([10_000.0, -10_000.0, 10_000.0]).is_ok());
        let (field, problem) = hover([1e300, 0.0, 1.0]).unwrap_err();
        assert_eq!(field, "position_m[0]");
        assert!(
            problem.contains("-10000..=10000 m") && problem.contains("1e300"),
            "{problem}"
        );
        assert_eq!(hover([0.0, f64::NAN, 1.0]).unwrap_err().0, "position_m[1]");
        assert_eq!(hover([0.0, 0.0, 1e300]).unwrap_err().0, "position_m[2]");
        assert_eq!(hover([0.0, 0.0, -1.0]).unwrap_err().0, "position_m[2]");
        let helix = |r: f64, w: f64, climb: f64| {
            TrajectorySpec::Helix {
                radius_m: r,
                center_m: [7.5, 7.5],
                angular_rate_rad_s: w,
                climb_rate_m_s: climb,
            }
            .validate()
            .map_err(|e| e.0)
        };
        assert_eq!(helix(5.0, 0.05, 0.1), Ok(()));
        assert_eq!(helix(1e9, 0.05, 0.1), Err("radius_m".to_string()));
        assert_eq!(
            helix(500.0, 0.5, 0.1),
            Err("angular_rate_rad_s".to_string())
        );
        assert_eq!(helix(5.0, 0.05, 1e20), Err("climb_rate_m_s".to_string()));
    }

    #[test]
    fn helix_matches_eq_23_and_its_derivatives() {
        let h = Trajectory::new(TrajectorySpec::paper_helix());
        let r0 = h.at(0.0);
        assert_eq!(r0.position_m, [12.5, 7.5, 0.0]);
        let t = 40.0;
        let r = h.at(t);
        assert!((r.position_m[0] - (5.0 * (0.05 * t).cos() + 7.5)).abs() < 1e-12);
        assert!((r.position_m[1] - (5.0 * (0.05 * t).sin() + 7.5)).abs() < 1e-12);
        assert!((r.position_m[2] - 0.1 * t).abs() < 1e-12);
        let dt = 1e-5;
        let (a, b) = (h.at(t - dt), h.at(t + dt));
        for k in 0..3 {
            let v = (b.position_m[k] - a.position_m[k]) / (2.0 * dt);
            let acc = (b.velocity_m_s[k] - a.velocity_m_s[k]) / (2.0 * dt);
            assert!((v - r.velocity_m_s[k]).abs() < 1e-7);
            assert!((acc - r.acceleration_m_s2[k]).abs() < 1e-7);
        }
    }
}
