//! What the rotors produce: [`rotor_wrench`] is the one definition (the plant sums it over the
//! rotors, B is its column per unit ω²), and the paper's Table II follows from B.
//!
//! The seed's eq. (6) is garbled (`docs/paper-errata.md`); this B is derived from the
//! geometry of [`crate::params`] and numbered so that Table II holds, which the tests prove.

use nalgebra::{SMatrix, SVector};

use crate::ROTOR_COUNT;
use crate::params::{ROTORS, VehicleParams};

/// B: maps squared rotor speeds (rad²/s², motor 1 first) to (u_f N, τφ N·m, τθ N·m, τψ N·m).
pub type EffectivenessMatrix = SMatrix<f64, 4, ROTOR_COUNT>;
/// A virtual input U = (u_f, τφ, τθ, τψ).
pub type VirtualInputVector = SVector<f64, 4>;
/// Squared rotor speeds v.
pub type SquaredSpeeds = SVector<f64, ROTOR_COUNT>;

/// What rotor `index` (0-based) gives for an effective squared speed `sq_rad2_s2` (ηᵢ·Ωᵢ²):
/// (thrust N along body z, roll N·m, pitch N·m, yaw N·m). The thrust Kf·sq acts at the rotor's
/// position (xᵢ, yᵢ), so r × F gives roll yᵢ·F and pitch −xᵢ·F; the drag torque ±Kt·sq about z
/// takes its sign from the spin direction.
pub fn rotor_wrench(params: &VehicleParams, index: usize, sq_rad2_s2: f64) -> [f64; 4] {
    let f = params.thrust_coefficient_n_s2_rad2 * sq_rad2_s2;
    let [x, y] = params.rotor_position_m(index);
    [
        f,
        y * f,
        -(x * f),
        ROTORS[index].spin.yaw_torque_sign() * params.drag_coefficient_n_m_s2_rad2 * sq_rad2_s2,
    ]
}

/// Builds B: column i is [`rotor_wrench`] of rotor i for a unit squared speed.
pub fn effectiveness_matrix(params: &VehicleParams) -> EffectivenessMatrix {
    EffectivenessMatrix::from_fn(|row, i| rotor_wrench(params, i, 1.0)[row])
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

/// B with the columns of the `failed` motors (1-based) set to zero: what the rotors left give.
pub fn without_motors(b: &EffectivenessMatrix, failed: &[usize]) -> EffectivenessMatrix {
    let mut out = *b;
    for &m in failed {
        out.set_column(m - 1, &VirtualInputVector::zeros());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b() -> EffectivenessMatrix {
        effectiveness_matrix(&VehicleParams::default())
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
    fn the_wrench_of_a_rotor_is_its_column_of_b_times_its_squared_speed() {
        let p = VehicleParams::default();
        let b = b();
        for i in 0..ROTOR_COUNT {
            let w = rotor_wrench(&p, i, 420_000.0);
            for row in 0..4 {
                let expected = b[(row, i)] * 420_000.0;
                assert!(
                    (w[row] - expected).abs() <= 1e-12 * expected.abs(),
                    "rotor {i} row {row}"
                );
            }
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
        let healthy = without_motors(&b(), &[1, 3, 5, 7]);
        assert_eq!(healthy.rank(1e-12 * healthy.norm()), 4);
        let yaw_sum: f64 = healthy.row(3).iter().sum();
        assert!(yaw_sum.abs() < 1e-20);
    }

    #[test]
    fn losing_every_rotor_on_one_side_is_not_controllable() {
        let b = without_motors(&b(), &[1, 2, 3, 4]);
        assert!(b.rank(1e-12 * b.norm()) < 4);
    }
}
