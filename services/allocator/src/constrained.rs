//! Allocation that respects the motor limits.
//!
//! - [`min_norm_qp`]: the exact solution of the seed's constrained problem (the second
//!   eq. 26): min ½vᵀv subject to B v = u and v_min ≤ v ≤ v_max, by a primal–dual active-set
//!   iteration whose result is checked against the KKT conditions ([`kkt_violation`]). Used
//!   offline to build the allocation table.
//! - [`ConstrainedAllocator`]: the run-time allocator of the hybrid method — the redistributed
//!   pseudo-inverse of flight stacks: allocate, pin the rotors that cross a limit at that limit,
//!   reallocate the rest among the others; if the demand cannot be met, **thrust, roll and pitch
//!   keep priority over yaw** (yaw is added afterwards, as much as the limits allow). Fixed
//!   number of iterations, no allocation, deterministic.

use nalgebra::{SMatrix, SVector};
use octo_model::ROTOR_COUNT;

use octo_model::effectiveness::{EffectivenessMatrix, SquaredSpeeds, VirtualInputVector};

/// Why a constrained problem has no solution.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QpError {
    /// The motors left free cannot produce all four axes.
    RankDeficient,
    /// No v within the bounds gives B v = u.
    Infeasible,
}

/// Scales rows so that thrust (N) and torques (N·m) weigh alike in rank tests.
fn row_scale(b: &EffectivenessMatrix) -> [f64; 4] {
    std::array::from_fn(|r| 1.0 / b.row(r).norm().max(f64::MIN_POSITIVE))
}

/// All four rows of U.
const ALL_ROWS: [bool; 4] = [true; 4];
/// Thrust, roll and pitch only.
const NO_YAW: [bool; 4] = [true, true, true, false];

/// Min-norm solution of B_F v_F = rhs on the rows `rows` over the free set `free` (other
/// entries 0), with the multipliers λ (v_F = B_Fᵀλ). `None` when B_F is rank deficient on
/// those rows.
fn min_norm_rows(
    b: &EffectivenessMatrix,
    free: &[bool; ROTOR_COUNT],
    rhs: &VirtualInputVector,
    rows: &[bool; 4],
) -> Option<(SquaredSpeeds, VirtualInputVector)> {
    let scale = row_scale(b);
    let s = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::<f64, 4>::from_fn(|r, _| {
        if rows[r] { scale[r] } else { 0.0 }
    }));
    let mut bf = s * b;
    for (i, &f) in free.iter().enumerate() {
        if !f {
            bf.set_column(i, &SVector::<f64, 4>::zeros());
        }
    }
    let mut gram = bf * bf.transpose();
    for (r, &active) in rows.iter().enumerate() {
        if !active {
            gram[(r, r)] = 1.0;
        }
    }
    if gram.determinant().abs() < 1e-12 {
        return None;
    }
    let lambda_scaled = gram.try_inverse()? * (s * rhs);
    let v = bf.transpose() * lambda_scaled;
    Some((v, s * lambda_scaled))
}

/// [`min_norm_rows`] on all four rows.
fn min_norm_on(
    b: &EffectivenessMatrix,
    free: &[bool; ROTOR_COUNT],
    rhs: &VirtualInputVector,
) -> Option<(SquaredSpeeds, VirtualInputVector)> {
    min_norm_rows(b, free, rhs, &ALL_ROWS)
}

/// Largest violation of the KKT conditions of min ½vᵀv, B v = u, lb ≤ v ≤ ub at `v`
/// (0 at the optimum): primal feasibility (relative) and, for the rotors at a bound, the sign
/// of their multipliers.
pub fn kkt_violation(
    b: &EffectivenessMatrix,
    u: &VirtualInputVector,
    lb: &SquaredSpeeds,
    ub: &SquaredSpeeds,
    v: &SquaredSpeeds,
) -> f64 {
    let scale = row_scale(b);
    let mut worst: f64 = 0.0;
    let residual = b * v - u;
    for r in 0..4 {
        worst = worst.max((residual[r] * scale[r]).abs() / ub.max().max(1.0));
    }
    for i in 0..ROTOR_COUNT {
        worst = worst
            .max((lb[i] - v[i]).max(0.0) / ub.max())
            .max((v[i] - ub[i]).max(0.0) / ub.max());
    }
    // Stationarity: v = Bᵀλ + μ with μ ≥ 0 at a lower bound, μ ≤ 0 at an upper bound, μ = 0
    // inside. Estimate λ from the rotors strictly inside the bounds.
    let tol = 1e-9 * ub.max();
    let inside: [bool; ROTOR_COUNT] =
        std::array::from_fn(|i| v[i] > lb[i] + tol && v[i] < ub[i] - tol);
    if let Some((_, lambda)) = min_norm_on(b, &inside, &(b * v.component_mul(&mask(&inside)))) {
        let mu = v - b.transpose() * lambda;
        for i in 0..ROTOR_COUNT {
            let rel = mu[i] / ub.max();
            if inside[i] {
                worst = worst.max(rel.abs());
            } else if (v[i] - lb[i]).abs() <= tol && lb[i] < ub[i] {
                worst = worst.max((-rel).max(0.0));
            } else if (v[i] - ub[i]).abs() <= tol && lb[i] < ub[i] {
                worst = worst.max(rel.max(0.0));
            }
        }
    }
    worst
}

fn mask(free: &[bool; ROTOR_COUNT]) -> SquaredSpeeds {
    SquaredSpeeds::from_fn(|i, _| if free[i] { 1.0 } else { 0.0 })
}

/// Exact solution of min ½vᵀv s.t. B v = u, lb ≤ v ≤ ub (primal–dual active set).
pub fn min_norm_qp(
    b: &EffectivenessMatrix,
    u: &VirtualInputVector,
    lb: &SquaredSpeeds,
    ub: &SquaredSpeeds,
) -> Result<SquaredSpeeds, QpError> {
    // State: each rotor is free, or pinned at its lower or upper bound.
    let mut free: [bool; ROTOR_COUNT] = std::array::from_fn(|i| lb[i] < ub[i]);
    let mut pinned = SquaredSpeeds::from_fn(|i, _| if free[i] { 0.0 } else { lb[i] });
    for _ in 0..64 {
        let rhs = u - b * pinned;
        let Some((v_free, lambda)) = min_norm_on(b, &free, &rhs) else {
            return Err(if free.iter().filter(|f| **f).count() < 4 {
                QpError::Infeasible
            } else {
                QpError::RankDeficient
            });
        };
        let v = v_free + pinned;
        // Most violated bound among the free rotors: pin it.
        let mut worst: Option<(usize, f64, f64)> = None;
        for i in 0..ROTOR_COUNT {
            if !free[i] {
                continue;
            }
            let (excess, bound) = if v[i] < lb[i] {
                (lb[i] - v[i], lb[i])
            } else {
                (v[i] - ub[i], ub[i])
            };
            if excess > 1e-12 * ub.max() && worst.is_none_or(|w| excess > w.1) {
                worst = Some((i, excess, bound));
            }
        }
        if let Some((i, _, bound)) = worst {
            free[i] = false;
            pinned[i] = bound;
            continue;
        }
        // Feasible: release a pinned rotor whose multiplier has the wrong sign.
        let mut release: Option<(usize, f64)> = None;
        for i in 0..ROTOR_COUNT {
            if free[i] || lb[i] >= ub[i] {
                continue;
            }
            let mu = v[i] - (b.transpose() * lambda)[i];
            let wrong = if pinned[i] <= lb[i] { -mu } else { mu };
            if wrong > 1e-12 * ub.max() && release.is_none_or(|r| wrong > r.1) {
                release = Some((i, wrong));
            }
        }
        match release {
            Some((i, _)) => {
                free[i] = true;
                pinned[i] = 0.0;
            }
            None => return Ok(v),
        }
    }
    Err(QpError::Infeasible)
}

/// The run-time constrained allocator (redistributed pseudo-inverse with thrust, roll and
/// pitch priority over yaw).
#[derive(Debug, Clone)]
pub struct ConstrainedAllocator {
    b: EffectivenessMatrix,
    min_sq: f64,
    max_sq: f64,
}

impl ConstrainedAllocator {
    /// An allocator for B with rotor speed limits `[min, max]` rad/s.
    pub fn new(
        b: EffectivenessMatrix,
        rotor_speed_min_rad_s: f64,
        rotor_speed_max_rad_s: f64,
    ) -> Self {
        Self {
            b,
            min_sq: rotor_speed_min_rad_s.powi(2),
            max_sq: rotor_speed_max_rad_s.powi(2),
        }
    }

    /// Redistributes `target` (rows listed in `rows`, others 0 in B) over the `usable` rotors,
    /// starting from `base` (already allocated, counts against the limits). Returns the
    /// increment and whether it met the target within the limits.
    fn redistribute(
        &self,
        b: &EffectivenessMatrix,
        usable: &[bool; ROTOR_COUNT],
        base: &SquaredSpeeds,
        target: &VirtualInputVector,
        rows: &[bool; 4],
    ) -> (SquaredSpeeds, bool) {
        let mut free = *usable;
        let mut pinned = SquaredSpeeds::zeros();
        let mut last = SquaredSpeeds::zeros();
        for _ in 0..ROTOR_COUNT {
            let rhs = target - b * pinned;
            let Some((dv, _)) = min_norm_rows(b, &free, &rhs, rows) else {
                // Not enough rotors left free: keep the last full allocation, within limits.
                return (last, false);
            };
            let v = dv + pinned;
            last = v;
            let mut any = false;
            for i in 0..ROTOR_COUNT {
                if !free[i] {
                    continue;
                }
                let total = base[i] + v[i];
                if total > self.max_sq {
                    pinned[i] = self.max_sq - base[i];
                    free[i] = false;
                    any = true;
                } else if total < self.min_sq {
                    pinned[i] = self.min_sq - base[i];
                    free[i] = false;
                    any = true;
                }
            }
            if !any {
                return (v, true);
            }
        }
        (pinned, false)
    }

    /// Squared speeds for `u` with the motors whose `health` is 0 switched off. Always within
    /// the limits. When u is out of reach, thrust, roll and pitch are met first and yaw is
    /// scaled down to what remains.
    pub fn allocate(&self, u: &VirtualInputVector, health: &[f64; ROTOR_COUNT]) -> SquaredSpeeds {
        let usable: [bool; ROTOR_COUNT] = std::array::from_fn(|i| health[i] > 0.0);
        let mut b = self.b;
        for (i, &h) in health.iter().enumerate() {
            let col = b.column(i) * h.clamp(0.0, 1.0);
            b.set_column(i, &col);
        }
        let zero = SquaredSpeeds::zeros();
        let (v, ok) = self.redistribute(&b, &usable, &zero, u, &ALL_ROWS);
        if ok {
            return v;
        }
        // Priority: thrust, roll, pitch without yaw first…
        let (v3, _) = self.redistribute(&b, &usable, &zero, u, &NO_YAW);
        let v3 = v3.map(|x| x.clamp(self.min_sq, self.max_sq));
        let v3 = v3.component_mul(&mask(&usable));
        // …then as much yaw as the limits leave, along the yaw-only direction that keeps the
        // other three axes unchanged.
        let yaw_only = VirtualInputVector::new(0.0, 0.0, 0.0, u[3] - (b * v3)[3]);
        let Some((d, _)) = min_norm_on(&b, &usable, &yaw_only) else {
            return v3;
        };
        let mut alpha: f64 = 1.0;
        for i in 0..ROTOR_COUNT {
            if d[i] > 0.0 {
                alpha = alpha.min((self.max_sq - v3[i]) / d[i]);
            } else if d[i] < 0.0 {
                alpha = alpha.min((self.min_sq - v3[i]) / d[i]);
            }
        }
        let v = v3 + d * alpha.max(0.0);
        v.map(|x| x.clamp(self.min_sq, self.max_sq))
            .component_mul(&mask(&usable))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::effectiveness_matrix;
    use octo_model::params::VehicleParams;

    fn setup() -> (
        EffectivenessMatrix,
        SquaredSpeeds,
        SquaredSpeeds,
        VehicleParams,
    ) {
        let p = VehicleParams::default();
        let b = effectiveness_matrix(&p);
        (
            b,
            SquaredSpeeds::zeros(),
            SquaredSpeeds::repeat(p.rotor_speed_max_rad_s.powi(2)),
            p,
        )
    }

    fn failed(ub: &SquaredSpeeds, motors: &[usize]) -> SquaredSpeeds {
        let mut ub = *ub;
        for &m in motors {
            ub[m - 1] = 0.0;
        }
        ub
    }

    #[test]
    fn qp_equals_the_pseudo_inverse_when_no_bound_is_active() {
        let (b, lb, ub, p) = setup();
        let u = VirtualInputVector::new(p.mass_kg * p.gravity_m_s2, 0.1, -0.1, 0.01);
        let v = min_norm_qp(&b, &u, &lb, &ub).unwrap();
        let pinv = b.transpose() * (b * b.transpose()).try_inverse().unwrap() * u;
        assert!((v - pinv).norm() < 1e-9 * pinv.norm());
        assert!(kkt_violation(&b, &u, &lb, &ub, &v) < 1e-9);
    }

    #[test]
    fn qp_solves_hover_on_the_four_rotors_left() {
        let (b, lb, ub, p) = setup();
        let ub = failed(&ub, &[1, 3, 5, 7]);
        let u = VirtualInputVector::new(p.mass_kg * p.gravity_m_s2, 0.0, 0.0, 0.0);
        let v = min_norm_qp(&b, &u, &lb, &ub).unwrap();
        for m in [2, 4, 6, 8] {
            assert!((v[m - 1].sqrt() - p.hover_rotor_speed_rad_s(4)).abs() < 1e-6);
        }
        assert!(kkt_violation(&b, &u, &lb, &ub, &v) < 1e-9);
    }

    #[test]
    fn qp_reports_an_impossible_hover() {
        let (b, lb, ub, p) = setup();
        let u = VirtualInputVector::new(p.mass_kg * p.gravity_m_s2, 0.0, 0.0, 0.0);
        assert!(min_norm_qp(&b, &u, &lb, &failed(&ub, &[1, 2, 3, 4])).is_err());
        // Too much thrust for the rotors left.
        let u = VirtualInputVector::new(30.0, 0.0, 0.0, 0.0);
        assert!(min_norm_qp(&b, &u, &lb, &failed(&ub, &[1, 3, 5, 7])).is_err());
    }

    #[test]
    fn qp_finds_the_optimum_when_bounds_are_active() {
        // A demand whose min-norm solution drives some rotors below zero: the QP pins them and
        // the KKT conditions certify the result.
        let (b, lb, ub, p) = setup();
        let u = VirtualInputVector::new(p.mass_kg * p.gravity_m_s2, 3.0, 0.0, 0.08);
        let pinv = b.transpose() * (b * b.transpose()).try_inverse().unwrap() * u;
        assert!(
            pinv.min() < 0.0,
            "test case must saturate the plain pseudo-inverse"
        );
        let v = min_norm_qp(&b, &u, &lb, &ub).unwrap();
        assert!(v.min() >= 0.0 && v.max() <= ub.max());
        assert!((b * v - u).norm() < 1e-9 * u.norm());
        assert!(kkt_violation(&b, &u, &lb, &ub, &v) < 1e-9);
    }

    #[test]
    fn constrained_allocator_meets_a_demand_the_clamped_pseudo_inverse_misses() {
        // Motors 1, 3, 5, 7 failed; a strong roll demand with yaw. The plain eq. (28)
        // solution exceeds the speed limit on two rotors; clamping them loses roll torque. The
        // constrained allocator keeps thrust and roll exact and gives up yaw only.
        let (b, _, _, p) = setup();
        let mut health = [1.0; 8];
        for m in [1, 3, 5, 7] {
            health[m - 1] = 0.0;
        }
        let u = VirtualInputVector::new(p.mass_kg * p.gravity_m_s2, 1.6, 0.0, 0.03);
        let max_sq = p.rotor_speed_max_rad_s.powi(2);
        let plain = crate::weighted::allocate_weighted(&b, &health, &u).unwrap();
        assert!(
            plain.max() > max_sq,
            "the plain allocation must saturate: {plain}"
        );
        let clamped = plain.map(|x| x.clamp(0.0, max_sq));
        let plain_err = b * clamped - u;
        let alloc = ConstrainedAllocator::new(b, 0.0, p.rotor_speed_max_rad_s);
        let v = alloc.allocate(&u, &health);
        assert!(v.max() <= max_sq + 1e-6 && v.min() >= 0.0);
        let err = b * v - u;
        assert!(
            err[0].abs() < 1e-9 && err[1].abs() < 1e-9 && err[2].abs() < 1e-9,
            "{err}"
        );
        assert!(plain_err[1].abs() > 0.05, "clamping lost roll: {plain_err}");
        for m in [1, 3, 5, 7] {
            assert_eq!(v[m - 1], 0.0);
        }
    }

    #[test]
    fn constrained_allocator_is_exact_inside_the_limits() {
        let (b, _, _, p) = setup();
        let alloc = ConstrainedAllocator::new(b, 0.0, p.rotor_speed_max_rad_s);
        let u = VirtualInputVector::new(20.0, 0.2, -0.3, 0.02);
        let v = alloc.allocate(&u, &[1.0; 8]);
        assert!((b * v - u).norm() < 1e-9 * u.norm());
    }
}
