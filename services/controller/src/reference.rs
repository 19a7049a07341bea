//! References: the paper's helix (eq. 23) and hover-at-point.

use shared_types::scenario::TrajectorySpec;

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
