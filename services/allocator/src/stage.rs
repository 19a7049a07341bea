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
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{FaultEstimate, MotorCommand, VirtualInput, saturation};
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
    Online(OnlineCache),
    Offline(Box<AllocationTable>),
    Constrained(ConstrainedAllocator),
}

/// The allocation matrix of eq. (28) for the health weights it was computed for: the weights
/// change only when the FDD's estimate does, so the matrix is computed once per change and
/// reused (the same matrix, so the same commands bit for bit as computing it every frame).
#[derive(Debug, Clone)]
struct OnlineCache {
    health: [f64; ROTOR_COUNT],
    matrix: OnlineMatrix,
}

// Held inline on purpose (256 bytes, one per stage): a Box would allocate on every change of
// the fault set, inside the frame loop.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy)]
enum OnlineMatrix {
    /// Not computed yet.
    None,
    /// Eq. (28), or least squares over the motors left when they cannot produce every axis.
    Matrix(nalgebra::SMatrix<f64, ROTOR_COUNT, 4>),
    /// Not even least squares exists: every command 0.
    Zero,
}

impl OnlineCache {
    fn new() -> Self {
        Self {
            health: [f64::NAN; ROTOR_COUNT],
            matrix: OnlineMatrix::None,
        }
    }

    /// The matrix for `health` (recomputed only when `health` differs, bit for bit, from the
    /// last call's).
    fn matrix_for(&mut self, b: &EffectivenessMatrix, health: &[f64; ROTOR_COUNT]) -> OnlineMatrix {
        let same = self
            .health
            .iter()
            .zip(health)
            .all(|(a, h)| a.to_bits() == h.to_bits());
        if !same || matches!(self.matrix, OnlineMatrix::None) {
            self.health = *health;
            self.matrix = match weighted_pseudo_inverse(b, health) {
                Some(m) => OnlineMatrix::Matrix(m),
                // The motors left cannot produce every axis: least squares over them.
                None => {
                    let mut bh = *b;
                    for (i, &h) in health.iter().enumerate() {
                        if h <= 0.0 {
                            bh.set_column(i, &nalgebra::SVector::<f64, 4>::zeros());
                        }
                    }
                    bh.pseudo_inverse(1e-12)
                        .map_or(OnlineMatrix::Zero, OnlineMatrix::Matrix)
                }
            };
        }
        self.matrix
    }
}

/// The allocator stage of one method.
#[derive(Debug, Clone)]
pub struct AllocatorStage {
    b: EffectivenessMatrix,
    min_sq: f64,
    max_sq: f64,
    kind: Kind,
    /// The fixed pseudo-inverse: what a frame whose allocation came out non-finite gets.
    nominal: FixedAllocator,
    /// Frames whose allocation came out non-finite (see [`AllocatorStage::allocate`]).
    fallbacks: u64,
}

impl AllocatorStage {
    /// The stage for `method` on the vehicle `params`.
    pub fn for_method(method: Method, params: &VehicleParams) -> Result<Self, AllocatorError> {
        let b = effectiveness_matrix(params);
        let kind = match method {
            Method::Pid | Method::Sta => Kind::Fixed(FixedAllocator::new(params)?),
            Method::AftcOnline => Kind::Online(OnlineCache::new()),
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
            nominal: FixedAllocator::new(params)?,
            fallbacks: 0,
        })
    }

    /// Frames whose allocation came out non-finite and were flown on the fixed pseudo-inverse.
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }

    /// Rotor speed commands (rad/s, within the limits) for U and the fault estimate: always
    /// finite, whatever the inputs. Should the method's allocation come out NaN (an overflow on
    /// absurd inputs: the receivers refuse those, this is the last line), the frame gets the
    /// fixed pseudo-inverse's (counted in [`Self::fallbacks`]), and a NaN left even then the
    /// lowest speed.
    pub fn allocate(
        &mut self,
        thrust_n: f64,
        torque_n_m: &[f64; 3],
        estimate: &FaultEstimate,
    ) -> [f64; ROTOR_COUNT] {
        let u = VirtualInputVector::new(thrust_n, torque_n_m[0], torque_n_m[1], torque_n_m[2]);
        let failed = estimate.failed_mask;
        let v: SquaredSpeeds = match &mut self.kind {
            Kind::Fixed(f) => f.squared_speeds(&u),
            Kind::Online(cache) => match cache.matrix_for(&self.b, &estimate.health) {
                OnlineMatrix::Matrix(m) => m * u,
                OnlineMatrix::Zero | OnlineMatrix::None => SquaredSpeeds::zeros(),
            },
            Kind::Offline(table) => table.allocate(failed, &u),
            Kind::Constrained(c) => c.allocate(&u, &estimate.health),
        };
        let v = if v.iter().any(|x| x.is_nan()) {
            self.fallbacks += 1;
            self.nominal.squared_speeds(&u)
        } else {
            v
        };
        std::array::from_fn(|i| {
            let off = failed & (1 << i) != 0 && !matches!(self.kind, Kind::Fixed(_));
            if off {
                0.0
            } else if v[i].is_nan() {
                self.min_sq.sqrt()
            } else {
                v[i].clamp(self.min_sq, self.max_sq).sqrt()
            }
        })
    }
}

impl AllocatorStage {
    /// The motor command of the frame of `u`: [`Self::allocate`]'s speeds, with what they make
    /// by the allocator's model (B times the squared commands; a motor it takes as failed is
    /// commanded 0 and gives nothing) and the axes that fall short of `u`
    /// ([`saturation::mask`]). Stamped with `u`'s header.
    pub fn command(&mut self, u: &VirtualInput, estimate: &FaultEstimate) -> MotorCommand {
        let speeds = self.allocate(u.thrust_n, &u.torque_n_m, estimate);
        let made = self.b * SquaredSpeeds::from_fn(|i, _| speeds[i] * speeds[i]);
        let demand = [
            u.thrust_n,
            u.torque_n_m[0],
            u.torque_n_m[1],
            u.torque_n_m[2],
        ];
        let achieved = [made[0], made[1], made[2], made[3]];
        MotorCommand {
            header: u.header,
            rotor_speed_cmd_rad_s: speeds,
            achieved_thrust_n: made[0],
            achieved_torque_n_m: [made[1], made[2], made[3]],
            saturated_mask: saturation::mask(&demand, &achieved),
        }
    }
}

/// The state: the fallback count. Every allocation is a function of the frame's inputs: the
/// fixed and offline ones and the constrained allocator keep nothing between frames, and the
/// cached eq. (28) matrix is recomputed from the next estimate's weights, bit for bit the same
/// (see `the_cached_weighted_allocation_equals_a_fresh_one`).
impl Checkpointed for AllocatorStage {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.u64(self.fallbacks);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        self.fallbacks = r.u64()?;
        Ok(())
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
            let mut s = AllocatorStage::for_method(m, &p).unwrap();
            let w = s.allocate(
                p.mass_kg * p.gravity_m_s2,
                &[0.0; 3],
                &FaultEstimate::default(),
            );
            assert!(w.iter().all(|x| (x - hover).abs() < 1e-6), "{m}: {w:?}");
        }
    }

    /// Proves the cached eq. (28) matrix changes nothing: through a sequence of fault
    /// estimates (healthy, four failed, healthy again, a partial weight, a set that cannot
    /// produce every axis), a stage that has seen the whole sequence commands exactly what a
    /// fresh stage commands for each estimate.
    #[test]
    fn the_cached_weighted_allocation_equals_a_fresh_one() {
        let p = VehicleParams::default();
        let estimate = |mask: u8, health: [f64; 8]| FaultEstimate {
            failed_mask: mask,
            health,
            ..Default::default()
        };
        let sequence = [
            FaultEstimate::default(),
            estimate(0b0101_0101, [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]),
            FaultEstimate::default(),
            estimate(0, [0.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]),
            estimate(0b0000_1111, [0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0]),
            estimate(0b0101_0101, [0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0]),
        ];
        let mut seasoned = AllocatorStage::for_method(Method::AftcOnline, &p).unwrap();
        for (k, e) in sequence.iter().enumerate() {
            for torque in [[0.0, 0.0, 0.0], [0.3, -0.2, 0.01]] {
                let thrust = p.mass_kg * p.gravity_m_s2 * (1.0 + 0.01 * k as f64);
                let got = seasoned.allocate(thrust, &torque, e);
                let mut fresh = AllocatorStage::for_method(Method::AftcOnline, &p).unwrap();
                let want = fresh.allocate(thrust, &torque, e);
                let bits = |w: [f64; 8]| w.map(f64::to_bits);
                assert_eq!(bits(got), bits(want), "estimate {k}, torque {torque:?}");
            }
        }
    }

    /// Proves the command reports what it applied: a hover demand is met (nothing saturated,
    /// B·u equal to it), a yaw demand past what the motors can give is flagged on yaw from
    /// above and its achieved yaw is the most the clamped speeds make, and a negative thrust
    /// is flagged from below.
    #[test]
    fn the_command_reports_what_it_achieved_and_which_axes_saturate() {
        let p = VehicleParams::default();
        let hover_n = p.mass_kg * p.gravity_m_s2;
        for m in Method::ALL {
            let mut s = AllocatorStage::for_method(m, &p).unwrap();
            let u = |thrust_n: f64, yaw_n_m: f64| VirtualInput {
                thrust_n,
                torque_n_m: [0.0, 0.0, yaw_n_m],
                ..Default::default()
            };
            let healthy = FaultEstimate::default();
            let c = s.command(&u(hover_n, 0.0), &healthy);
            assert_eq!(c.saturated_mask, 0, "{m}: {c:?}");
            assert!((c.achieved_thrust_n - hover_n).abs() < 1e-9, "{m}: {c:?}");
            let c = s.command(&u(hover_n, 5.0), &healthy);
            assert_eq!(
                c.saturated_mask & saturation::high(3),
                saturation::high(3),
                "{m}: {c:?}"
            );
            assert!(c.achieved_torque_n_m[2] < 5.0 && c.achieved_torque_n_m[2] > 0.0);
            let c = s.command(&u(-10.0, 0.0), &healthy);
            assert_eq!(
                c.saturated_mask & saturation::low(0),
                saturation::low(0),
                "{m}: {c:?}"
            );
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
            let mut s = AllocatorStage::for_method(m, &p).unwrap();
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
