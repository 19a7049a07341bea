//! The 3-D view: the world → body transform and a scene of the vehicle — its eight rotors as
//! discs on their arms (odd motors above, even below; a failed one red) and the reference path.
//! Foxglove's 3-D panel draws it with the frames `world` and `body`.

use foxglove::messages::{
    Color, CylinderPrimitive, FrameTransform, FrameTransforms, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, Timestamp, Vector3, line_primitive,
};
use octo_model::params::VehicleParams;
use octo_model::trajectory::{Trajectory, TrajectorySpec};
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

/// The world frame (z up).
pub const WORLD_FRAME: &str = "world";
/// The vehicle's body frame.
pub const BODY_FRAME: &str = "body";

/// A rotor counts as failed in the scene below this effectiveness.
const FAILED_BELOW: f64 = 0.5;

/// The log time of a frame in simulated time, ns.
pub fn sim_time_ns(frame: u64) -> u64 {
    frame.saturating_mul((FRAME_PERIOD_S * 1e9) as u64)
}

fn timestamp(ns: u64) -> Timestamp {
    Timestamp::new(
        u32::try_from(ns / 1_000_000_000).unwrap_or(u32::MAX),
        (ns % 1_000_000_000) as u32,
    )
}

/// The world → body transform at `ns` for the position and the attitude (w, x, y, z).
pub fn transform(ns: u64, position_m: [f64; 3], attitude_wxyz: [f64; 4]) -> FrameTransforms {
    let [w, x, y, z] = attitude_wxyz;
    FrameTransforms {
        transforms: vec![FrameTransform {
            timestamp: Some(timestamp(ns)),
            parent_frame_id: WORLD_FRAME.to_string(),
            child_frame_id: BODY_FRAME.to_string(),
            translation: Some(Vector3 {
                x: position_m[0],
                y: position_m[1],
                z: position_m[2],
            }),
            rotation: Some(Quaternion { x, y, z, w }),
        }],
    }
}

/// The body → world quaternion (w, x, y, z) of Z-Y-X Euler angles (roll, pitch, yaw).
pub fn quaternion_of_euler(attitude_rad: [f64; 3]) -> [f64; 4] {
    let [r, p, y] = attitude_rad.map(|a| a * 0.5);
    let (sr, cr) = r.sin_cos();
    let (sp, cp) = p.sin_cos();
    let (sy, cy) = y.sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

fn color(r: f64, g: f64, b: f64, a: f64) -> Option<Color> {
    Some(Color { r, g, b, a })
}

/// The vehicle at `ns`: arms, and the rotors coloured by their effectiveness (grey healthy, red
/// failed, orange in between).
pub fn vehicle(ns: u64, params: &VehicleParams, effectiveness: &[f64; ROTOR_COUNT]) -> SceneUpdate {
    let rotor_diameter_m = params.arm_length_m * 0.9;
    let mut cylinders = Vec::with_capacity(ROTOR_COUNT);
    let mut arms = Vec::with_capacity(2 * ROTOR_COUNT);
    for (i, &eta) in effectiveness.iter().enumerate() {
        let [x, y] = params.rotor_position_m(i);
        let z = if i % 2 == 0 { 0.04 } else { -0.04 };
        let c = if eta < FAILED_BELOW {
            color(0.9, 0.1, 0.1, 0.9)
        } else if eta < 0.999 {
            color(1.0, 0.6, 0.1, 0.8)
        } else {
            color(0.6, 0.6, 0.65, 0.6)
        };
        cylinders.push(CylinderPrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x, y, z }),
                orientation: Some(Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.0,
                    w: 1.0,
                }),
            }),
            size: Some(Vector3 {
                x: rotor_diameter_m,
                y: rotor_diameter_m,
                z: 0.01,
            }),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color: c,
        });
        if i % 2 == 0 {
            arms.push(Point3 {
                x: 0.0,
                y: 0.0,
                z: 0.0,
            });
            arms.push(Point3 { x, y, z: 0.0 });
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(ns)),
            frame_id: BODY_FRAME.to_string(),
            id: "vehicle".to_string(),
            frame_locked: true,
            cylinders,
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineList as i32,
                thickness: 0.015,
                points: arms,
                color: color(0.2, 0.2, 0.25, 1.0),
                ..LinePrimitive::default()
            }],
            ..SceneEntity::default()
        }],
    }
}

/// The reference path of the run (2 points a second) in the world frame.
pub fn reference_path(ns: u64, trajectory: TrajectorySpec, duration_s: f64) -> SceneUpdate {
    let reference = Trajectory::new(trajectory);
    let points = (0..=(duration_s * 2.0).ceil() as u64)
        .map(|i| {
            let p = reference.at(i as f64 * 0.5).position_m;
            Point3 {
                x: p[0],
                y: p[1],
                z: p[2],
            }
        })
        .collect();
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![SceneEntity {
            timestamp: Some(timestamp(ns)),
            frame_id: WORLD_FRAME.to_string(),
            id: "reference-path".to_string(),
            lines: vec![LinePrimitive {
                r#type: line_primitive::Type::LineStrip as i32,
                thickness: 0.01,
                points,
                color: color(0.1, 0.6, 0.9, 0.9),
                ..LinePrimitive::default()
            }],
            ..SceneEntity::default()
        }],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the quaternion rotates as the Z-Y-X Euler angles do (a pure yaw and a pure roll).
    #[test]
    fn euler_to_quaternion_matches_the_convention() {
        let q = quaternion_of_euler([0.0, 0.0, std::f64::consts::FRAC_PI_2]);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((q[0] - h).abs() < 1e-12 && (q[3] - h).abs() < 1e-12);
        let q = quaternion_of_euler([0.3, 0.0, 0.0]);
        assert!((q[1] - 0.15f64.sin()).abs() < 1e-12 && q[2].abs() < 1e-12);
    }

    /// Proves a failed rotor is drawn red and a healthy one is not.
    #[test]
    fn a_failed_rotor_is_red() {
        let mut eta = [1.0; ROTOR_COUNT];
        eta[2] = 0.0;
        let s = vehicle(0, &VehicleParams::default(), &eta);
        let c = &s.entities[0].cylinders;
        assert!(c[2].color.as_ref().is_some_and(|c| c.r > 0.8 && c.g < 0.2));
        assert!(c[0].color.as_ref().is_some_and(|c| c.g > 0.5));
    }
}
