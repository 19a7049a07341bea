//! The allocator stage: one allocation per method, turning the controller's virtual input and
//! the FDD's fault estimate of frame k into the rotor commands of frame k.
//!
//! | method | allocation |
//! |---|---|
//! | `pid`, `sta` | fixed pseudo-inverse (ignores the fault estimate) |
//! | `aftc-online` | weighted pseudo-inverse, eq. (28), weights = estimated health |
//! | `aftc-offline` | lookup in the offline table by the set of motors declared failed |
//! | `hybrid` | constrained allocator (limits respected, yaw last), weights = health |
//!
//! Whatever the allocation, the result is clamped to the motor limits and converted to rotor
//! speeds ω = √v.

use octo_model::ROTOR_COUNT;
use octo_model::params::VehicleParams;
use shared_types::messages::FaultEstimate;
use shared_types::scenario::Method;

use crate::constrained::ConstrainedAllocator;
use crate::table::AllocationTable;
use crate::weighted::weighted_pseudo_inverse;
use crate::{
    AllocatorError, EffectivenessMatrix, FixedAllocator, SquaredSpeeds, VirtualInputVector,
    effectiveness_matrix,
};

/// Which allocation a stage runs.
#[derive(Debug, Clone)]
enum Kind {
    Fixed(FixedAllocator),
    Online,
    Offline(Box<AllocationTable>),
    Constrained(ConstrainedAllocator),
}

/// The allocator stage of one method.
#[derive(Debug, Clone)]
pub struct AllocatorStage {
    b: EffectivenessMatrix,
    min_sq: f64,
    max_sq: f64,
    kind: Kind,
}

impl AllocatorStage {
    /// The stage for `method` on the vehicle `params`.
    pub fn for_method(method: Method, params: &VehicleParams) -> Result<Self, AllocatorError> {
        let b = effectiveness_matrix(params);
        let kind = match method {
            Method::Pid | Method::Sta => Kind::Fixed(FixedAllocator::new(params)?),
            Method::AftcOnline => Kind::Online,
            Method::AftcOffline => Kind::Offline(Box::new(AllocationTable::for_vehicle(params))),
            Method::Hybrid => Kind::Constrained(ConstrainedAllocator::new(
                b,
                params.rotor_speed_min_rad_s,
                params.rotor_speed_max_rad_s,
            )),
        };
        Ok(Self {
            b,
            min_sq: params.rotor_speed_min_rad_s.powi(2),
            max_sq: params.rotor_speed_max_rad_s.powi(2),
            kind,
        })
    }

    /// Rotor speed commands (rad/s, within the limits) for U and the fault estimate.
    pub fn allocate(
        &self,
        thrust_n: f64,
        torque_n_m: &[f64; 3],
        estimate: &FaultEstimate,
    ) -> [f64; ROTOR_COUNT] {
        let u = VirtualInputVector::new(thrust_n, torque_n_m[0], torque_n_m[1], torque_n_m[2]);
        let failed = estimate.failed_mask;
        let v: SquaredSpeeds = match &self.kind {
            Kind::Fixed(f) => f.squared_speeds(&u),
            Kind::Online => match weighted_pseudo_inverse(&self.b, &estimate.health) {
                Some(m) => m * u,
                // The motors left cannot produce every axis: least squares over them.
                None => {
                    let mut bh = self.b;
                    for i in 0..ROTOR_COUNT {
                        if estimate.health[i] <= 0.0 {
                            bh.set_column(i, &nalgebra::SVector::<f64, 4>::zeros());
                        }
                    }
                    bh.pseudo_inverse(1e-12)
                        .map(|p| p * u)
                        .unwrap_or_else(|_| SquaredSpeeds::zeros())
                }
            },
            Kind::Offline(table) => table.allocate(failed, &u),
            Kind::Constrained(c) => c.allocate(&u, &estimate.health),
        };
        std::array::from_fn(|i| {
            let off = failed & (1 << i) != 0 && !matches!(self.kind, Kind::Fixed(_));
            if off {
                0.0
            } else {
                v[i].clamp(self.min_sq, self.max_sq).sqrt()
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_method_gives_hover_speeds_for_hover_thrust_when_healthy() {
        let p = VehicleParams::default();
        let hover = p.hover_rotor_speed_rad_s(8);
        for m in Method::ALL {
            let s = AllocatorStage::for_method(m, &p).unwrap();
            let w = s.allocate(
                p.mass_kg * p.gravity_m_s2,
                &[0.0; 3],
                &FaultEstimate::default(),
            );
            assert!(w.iter().all(|x| (x - hover).abs() < 1e-6), "{m}: {w:?}");
        }
    }

    #[test]
    fn active_methods_switch_off_motors_declared_failed() {
        let p = VehicleParams::default();
        let estimate = FaultEstimate {
            failed_mask: 0b0101_0101,
            health: [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0],
            ..Default::default()
        };
        for m in [Method::AftcOnline, Method::AftcOffline, Method::Hybrid] {
            let s = AllocatorStage::for_method(m, &p).unwrap();
            let w = s.allocate(p.mass_kg * p.gravity_m_s2, &[0.0; 3], &estimate);
            for i in [0, 2, 4, 6] {
                assert_eq!(w[i], 0.0, "{m}");
            }
            for i in [1, 3, 5, 7] {
                assert!(
                    (w[i] - p.hover_rotor_speed_rad_s(4)).abs() < 1e-6,
                    "{m}: {w:?}"
                );
            }
        }
    }
}
