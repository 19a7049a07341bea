//! Online reallocation by the weighted pseudo-inverse of the seed's eq. (28).
//!
//! v = E Bₕᵀ (Bₕ E Bₕᵀ)⁻¹ u minimises vᵀE⁻¹v subject to Bₕ v = u (`docs/paper-errata.md` §5), where
//! Bₕ = B·diag(h) is the effectiveness the FDD believes in (h = 1 healthy, 0 failed) and E =
//! diag(h) the weights: a motor declared failed gets v = 0. With every motor healthy it is the
//! fixed pseudo-inverse. The result is clamped to the motor limits afterwards — eq. (28) itself
//! knows nothing about them (see [`crate::constrained`] for the allocator that does).

use nalgebra::SMatrix;
use octo_model::ROTOR_COUNT;

use octo_model::effectiveness::{EffectivenessMatrix, SquaredSpeeds, VirtualInputVector};

/// The allocation matrix of eq. (28) for health weights `health`, or `None` when the motors
/// left cannot produce all four axes (Bₕ E Bₕᵀ singular).
pub fn weighted_pseudo_inverse(
    b: &EffectivenessMatrix,
    health: &[f64; ROTOR_COUNT],
) -> Option<SMatrix<f64, ROTOR_COUNT, 4>> {
    let mut bh = *b;
    for (i, &h) in health.iter().enumerate() {
        let column = bh.column(i) * h.clamp(0.0, 1.0);
        bh.set_column(i, &column);
    }
    let e =
        SMatrix::<f64, ROTOR_COUNT, ROTOR_COUNT>::from_diagonal(&SquaredSpeeds::from_fn(|i, _| {
            health[i].clamp(0.0, 1.0)
        }));
    let gram = bh * e * bh.transpose();
    // Relative singularity test: the Gram matrix of the healthy B has entries of very different
    // scales (Kf² vs Kt²), so compare each pivot with the full B's.
    let reference = b * b.transpose();
    let scaled = SMatrix::<f64, 4, 4>::from_fn(|r, c| {
        gram[(r, c)] / (reference[(r, r)] * reference[(c, c)]).sqrt()
    });
    if scaled.determinant().abs() < 1e-9 {
        return None;
    }
    let inv = gram.try_inverse()?;
    Some(e * bh.transpose() * inv)
}

/// Squared speeds for `u` by eq. (28); `None` when the healthy motors cannot produce all axes.
pub fn allocate_weighted(
    b: &EffectivenessMatrix,
    health: &[f64; ROTOR_COUNT],
    u: &VirtualInputVector,
) -> Option<SquaredSpeeds> {
    weighted_pseudo_inverse(b, health).map(|m| m * u)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::effectiveness_matrix;
    use octo_model::params::VehicleParams;

    #[test]
    fn all_healthy_is_the_plain_pseudo_inverse() {
        let b = effectiveness_matrix(&VehicleParams::default());
        let m = weighted_pseudo_inverse(&b, &[1.0; 8]).unwrap();
        let pinv = b.transpose() * (b * b.transpose()).try_inverse().unwrap();
        assert!((m - pinv).norm() < 1e-9 * pinv.norm());
    }

    #[test]
    fn failed_motors_get_nothing_and_u_is_reproduced() {
        let b = effectiveness_matrix(&VehicleParams::default());
        let mut health = [1.0; 8];
        for m in [1, 5, 3, 7] {
            health[m - 1] = 0.0;
        }
        let u = VirtualInputVector::new(19.62, 0.1, -0.05, 0.01);
        let v = allocate_weighted(&b, &health, &u).unwrap();
        for m in [1, 5, 3, 7] {
            assert_eq!(v[m - 1], 0.0);
        }
        let achieved = b * v;
        assert!((achieved - u).norm() < 1e-9 * u.norm(), "{achieved} vs {u}");
    }

    #[test]
    fn losing_a_whole_side_is_refused() {
        let b = effectiveness_matrix(&VehicleParams::default());
        let health = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0];
        assert!(weighted_pseudo_inverse(&b, &health).is_none());
    }
}
