//! `octo-allocator`: control allocation, from the virtual input U = (u_f, τφ, τθ, τψ) to eight
//! rotor speeds, through B of U = B·v (v = squared rotor speeds) from
//! [`octo_model::effectiveness`].
//!
//! May depend on: `octo-model`, `shared-types` (without its `zero-copy` feature), `nalgebra`,
//! `serde`, `thiserror`. No transport, no runtime, no other stage's crate.
//!
//! # Layout
//! - [`FixedAllocator`]: the fixed pseudo-inverse v = B⁺U of the passive methods, clamped to the
//!   motor limits.
//! - [`weighted`]: online reallocation by the weighted pseudo-inverse of eq. (28).
//! - [`constrained`]: the exact bounded problem of eq. (26) (offline) and the run-time
//!   saturation-aware allocator (redistributed pseudo-inverse, yaw last).
//! - [`table`]: the offline table over all 256 failed-motor subsets, stored in `data/`.
//! - [`stage`]: the allocator stage of each method — what the allocator process runs.
//!
//! Everything here is pure: no I/O, no clock, no allocation after construction.

#![forbid(unsafe_code)]

pub mod constrained;
pub mod stage;
pub mod table;
pub mod weighted;

use nalgebra::SMatrix;
use octo_model::ROTOR_COUNT;
use octo_model::effectiveness::{
    EffectivenessMatrix, SquaredSpeeds, VirtualInputVector, effectiveness_matrix,
};
use octo_model::params::VehicleParams;

/// Why an allocator could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum AllocatorError {
    /// B·Bᵀ is singular: the rotors left cannot produce every axis.
    #[error("the effectiveness matrix has rank below 4; the vehicle is not controllable")]
    RankDeficient,
}

/// Fixed pseudo-inverse allocation v = Bᵀ(BBᵀ)⁻¹U, clamped to [ω_min², ω_max²] per rotor.
/// Used by the passive methods: it does not know about faults.
#[derive(Debug, Clone)]
pub struct FixedAllocator {
    pseudo_inverse: SMatrix<f64, ROTOR_COUNT, 4>,
    min_sq_rad2_s2: f64,
    max_sq_rad2_s2: f64,
}

impl FixedAllocator {
    /// Builds the allocator for `params`.
    pub fn new(params: &VehicleParams) -> Result<Self, AllocatorError> {
        let b = effectiveness_matrix(params);
        let gram_inv = (b * b.transpose())
            .try_inverse()
            .ok_or(AllocatorError::RankDeficient)?;
        Ok(Self {
            pseudo_inverse: b.transpose() * gram_inv,
            min_sq_rad2_s2: params.rotor_speed_min_rad_s.powi(2),
            max_sq_rad2_s2: params.rotor_speed_max_rad_s.powi(2),
        })
    }

    /// The unclamped squared speeds v = B⁺U.
    pub fn squared_speeds(&self, u: &VirtualInputVector) -> SquaredSpeeds {
        self.pseudo_inverse * u
    }

    /// Rotor speed commands for U = (thrust N, τφ, τθ, τψ N·m), rad/s, within the limits.
    pub fn allocate(&self, thrust_n: f64, torque_n_m: &[f64; 3]) -> [f64; ROTOR_COUNT] {
        let u = VirtualInputVector::new(thrust_n, torque_n_m[0], torque_n_m[1], torque_n_m[2]);
        let v = self.squared_speeds(&u);
        std::array::from_fn(|i| v[i].clamp(self.min_sq_rad2_s2, self.max_sq_rad2_s2).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use octo_model::effectiveness::without_motors;

    fn b() -> EffectivenessMatrix {
        effectiveness_matrix(&VehicleParams::default())
    }

    #[test]
    fn fixed_allocation_after_losing_1_5_3_7_has_gain_one_half() {
        let p = VehicleParams::default();
        let alloc = FixedAllocator::new(&p).unwrap();
        let gain = without_motors(&b(), &[1, 3, 5, 7]) * alloc.pseudo_inverse;
        let diff = gain - SMatrix::<f64, 4, 4>::identity() * 0.5;
        assert!(diff.norm() < 1e-12, "{gain}");
    }

    #[test]
    fn allocation_reproduces_u_within_the_limits() {
        let p = VehicleParams::default();
        let alloc = FixedAllocator::new(&p).unwrap();
        let torque = [0.3, -0.2, 0.05];
        let w = alloc.allocate(21.0, &torque);
        let v = SquaredSpeeds::from_fn(|i, _| w[i] * w[i]);
        let u = b() * v;
        assert!((u[0] - 21.0).abs() < 1e-9);
        for k in 0..3 {
            assert!((u[k + 1] - torque[k]).abs() < 1e-9, "{u}");
        }
    }

    #[test]
    fn allocation_clamps_to_the_motor_limits() {
        let p = VehicleParams::default();
        let alloc = FixedAllocator::new(&p).unwrap();
        let w = alloc.allocate(200.0, &[0.0; 3]);
        assert!(w.iter().all(|&s| s == p.rotor_speed_max_rad_s));
        let w = alloc.allocate(0.0, &[2.0, 0.0, 0.0]);
        assert!(
            w.iter()
                .all(|&s| (0.0..=p.rotor_speed_max_rad_s).contains(&s))
        );
        assert!(w.contains(&0.0));
    }
}
