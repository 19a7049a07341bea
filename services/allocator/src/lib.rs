//! Control allocation: from the virtual input U = (u_f, τφ, τθ, τψ) to eight rotor speeds.
//!
//! # Layout
//! - [`effectiveness_matrix`]: B of U = B·v (v = squared rotor speeds), derived from the rotor
//!   geometry of [`shared_types::params`]. The seed's eq. (6) is garbled (design.md §2.1); this
//!   B is the one that makes the paper's Table II hold, and the tests prove it.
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

use nalgebra::{SMatrix, SVector};
use shared_types::ROTOR_COUNT;
use shared_types::params::{ROTORS, VehicleParams};

/// B: maps squared rotor speeds (rad²/s², motor 1 first) to (u_f N, τφ N·m, τθ N·m, τψ N·m).
pub type EffectivenessMatrix = SMatrix<f64, 4, ROTOR_COUNT>;
/// A virtual input U = (u_f, τφ, τθ, τψ).
pub type VirtualInputVector = SVector<f64, 4>;
/// Squared rotor speeds v.
pub type SquaredSpeeds = SVector<f64, ROTOR_COUNT>;

/// Builds B from the geometry. Column i holds what rotor i contributes per unit ω²:
/// thrust Kf along body z, roll torque Kf·yᵢ, pitch torque −Kf·xᵢ (r × F with F along +z),
/// and its drag torque ±Kt about z (sign by spin direction).
pub fn effectiveness_matrix(params: &VehicleParams) -> EffectivenessMatrix {
    let kf = params.thrust_coefficient_n_s2_rad2;
    let kt = params.drag_coefficient_n_m_s2_rad2;
    EffectivenessMatrix::from_fn(|row, i| {
        let [x, y] = params.rotor_position_m(i);
        match row {
            0 => kf,
            1 => kf * y,
            2 => -kf * x,
            _ => ROTORS[i].spin.yaw_torque_sign() * kt,
        }
    })
}

/// The paper's Table II: sign of the (roll, pitch, yaw) residuals r = y − ŷ when motor i (row)
/// fails, +1 or −1.
pub const PAPER_TABLE_II: [[i8; 3]; ROTOR_COUNT] = [
    [1, 1, 1],
    [1, 1, -1],
    [1, -1, -1],
    [1, -1, 1],
    [-1, -1, 1],
    [-1, -1, -1],
    [-1, 1, -1],
    [-1, 1, 1],
];

/// The residual sign pattern implied by B: losing motor i removes its column's torque, so the
/// measured angles fall behind the model's in the direction opposite to that column.
pub fn residual_sign_table(b: &EffectivenessMatrix) -> [[i8; 3]; ROTOR_COUNT] {
    let mut table = [[0; 3]; ROTOR_COUNT];
    for (i, row) in table.iter_mut().enumerate() {
        for (axis, sign) in row.iter_mut().enumerate() {
            *sign = if b[(axis + 1, i)] > 0.0 { -1 } else { 1 };
        }
    }
    table
}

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

    fn b() -> EffectivenessMatrix {
        effectiveness_matrix(&VehicleParams::default())
    }

    fn without(b: &EffectivenessMatrix, failed: &[usize]) -> EffectivenessMatrix {
        let mut out = *b;
        for &m in failed {
            out.set_column(m - 1, &SVector::<f64, 4>::zeros());
        }
        out
    }

    #[test]
    fn table_ii_derived_from_b_equals_the_papers() {
        assert_eq!(residual_sign_table(&b()), PAPER_TABLE_II);
    }

    #[test]
    fn magnitudes_are_those_of_the_geometry() {
        let p = VehicleParams::default();
        let arm = p.thrust_coefficient_n_s2_rad2 * p.arm_length_m * std::f64::consts::SQRT_2 / 2.0;
        for i in 0..ROTOR_COUNT {
            assert!((b()[(0, i)] - p.thrust_coefficient_n_s2_rad2).abs() < 1e-18);
            assert!((b()[(1, i)].abs() - arm).abs() < 1e-15);
            assert!((b()[(2, i)].abs() - arm).abs() < 1e-15);
            assert!((b()[(3, i)].abs() - p.drag_coefficient_n_m_s2_rad2).abs() < 1e-20);
        }
    }

    #[test]
    fn rows_are_mutually_orthogonal() {
        let b = b();
        for r in 0..4 {
            for s in (r + 1)..4 {
                let dot = b.row(r).dot(&b.row(s));
                let scale = b.row(r).norm() * b.row(s).norm();
                assert!(dot.abs() < 1e-12 * scale, "rows {r} and {s}: {dot}");
            }
        }
    }

    #[test]
    fn motors_2_4_6_8_alone_give_full_rank_and_balanced_yaw() {
        let healthy = without(&b(), &[1, 3, 5, 7]);
        assert_eq!(healthy.rank(1e-12 * healthy.norm()), 4);
        let yaw_sum: f64 = healthy.row(3).iter().sum();
        assert!(yaw_sum.abs() < 1e-20);
    }

    #[test]
    fn fixed_allocation_after_losing_1_5_3_7_has_gain_one_half() {
        let p = VehicleParams::default();
        let alloc = FixedAllocator::new(&p).unwrap();
        let gain = without(&b(), &[1, 3, 5, 7]) * alloc.pseudo_inverse;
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

    #[test]
    fn losing_every_rotor_on_one_side_is_not_controllable() {
        let b = without(&b(), &[1, 2, 3, 4]);
        assert!(b.rank(1e-12 * b.norm()) < 4);
    }
}
