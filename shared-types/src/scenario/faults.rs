//! The scenario's actuator faults (`[[faults]]`): the file form [`FaultSpec`], whose time,
//! motor, loss and mode may be drawn per flight, and the concrete [`Fault`] a flight carries
//! once [`FaultSpec::draw`] has fixed them.

use octo_model::{ROTOR_COUNT, frame_at_or_after};
use serde::de::{self, Deserializer, SeqAccess, Visitor};
use serde::{Deserialize, Serialize, Serializer};

use super::FieldError;
use super::bounds::{Bound, check, check_int, faults as b};

/// How a rotor fails.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureMode {
    /// The rotor gives (1 − ε) of its thrust and torque at its speed (the paper's eq. 15).
    #[default]
    Effectiveness,
    /// The propeller is gone: thrust and drag torque vanish, and the unloaded motor runs up
    /// towards its maximum speed whatever it is commanded.
    PropLoss,
    /// The motor stops driving: the rotor spins down under its own drag (with the rotor inertia
    /// of `[world.rotor]`; with none, at the motor's falling time constant) and the command no
    /// longer acts. Thrust and torque follow the falling speed.
    MotorStop,
}

impl FailureMode {
    /// Every mode, in file order.
    pub const ALL: [FailureMode; 3] = [
        FailureMode::Effectiveness,
        FailureMode::PropLoss,
        FailureMode::MotorStop,
    ];

    /// `effectiveness`, `prop-loss` or `motor-stop`.
    pub fn name(self) -> &'static str {
        match self {
            FailureMode::Effectiveness => "effectiveness",
            FailureMode::PropLoss => "prop-loss",
            FailureMode::MotorStop => "motor-stop",
        }
    }

    /// True for the default mode (the one the paper flies), so files and summaries that do
    /// not name a mode stay as they were.
    pub fn is_effectiveness(&self) -> bool {
        *self == FailureMode::Effectiveness
    }
}

impl std::fmt::Display for FailureMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The mode of a fault in the file: one mode, or `"any"` (drawn uniformly per flight).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ModeChoice {
    #[default]
    Effectiveness,
    PropLoss,
    MotorStop,
    /// One of the three, drawn per flight.
    Any,
}

impl ModeChoice {
    fn fixed(self) -> Option<FailureMode> {
        match self {
            ModeChoice::Effectiveness => Some(FailureMode::Effectiveness),
            ModeChoice::PropLoss => Some(FailureMode::PropLoss),
            ModeChoice::MotorStop => Some(FailureMode::MotorStop),
            ModeChoice::Any => None,
        }
    }
}

/// A number in the file: fixed (`t_s = 75.0`) or drawn uniformly per flight from a closed
/// interval (`t_s = [60.0, 90.0]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drawn {
    Fixed(f64),
    Uniform { low: f64, high: f64 },
}

impl Drawn {
    /// The smallest and largest value it can take.
    pub fn bounds(&self) -> (f64, f64) {
        match *self {
            Drawn::Fixed(v) => (v, v),
            Drawn::Uniform { low, high } => (low, high),
        }
    }

    /// Both ends within `bound` (its description is `what`, e.g. the run's length) and, for an
    /// interval, low <= high.
    fn check(&self, name: &str, bound: Bound, what: &str) -> Result<(), FieldError> {
        if let Drawn::Uniform { low, high } = *self
            && (low > high || low.is_nan() || high.is_nan())
        {
            return Err(FieldError::new(
                name,
                format!("is an interval [low, high] and needs low <= high, got [{low}, {high}]"),
            ));
        }
        let (low, high) = self.bounds();
        for v in [low, high] {
            if !bound.contains(v) {
                return Err(FieldError::new(
                    name,
                    format!("{what}, got {}", super::bounds::show(v)),
                ));
            }
        }
        Ok(())
    }
}

impl Serialize for Drawn {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match *self {
            Drawn::Fixed(v) => s.serialize_f64(v),
            Drawn::Uniform { low, high } => [low, high].serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Drawn {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Drawn;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number or an interval [low, high] to draw from")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Drawn, E> {
                Ok(Drawn::Fixed(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Drawn, E> {
                Ok(Drawn::Fixed(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Drawn, E> {
                Ok(Drawn::Fixed(v as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Drawn, A::Error> {
                let low: f64 = seq
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(0, &self))?;
                let high: f64 = seq
                    .next_element()?
                    .ok_or_else(|| de::Error::invalid_length(1, &self))?;
                if seq.next_element::<f64>()?.is_some() {
                    return Err(de::Error::invalid_length(3, &self));
                }
                Ok(Drawn::Uniform { low, high })
            }
        }
        d.deserialize_any(V)
    }
}

/// The motor of a fault in the file: one motor (`motor = 3`), a list to draw from
/// (`motor = [1, 3, 5, 7]`) or `"any"` of the eight.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum MotorChoice {
    One(u8),
    AnyOf(Vec<u8>),
    Any,
}

impl MotorChoice {
    /// The motors it can be.
    pub fn candidates(&self) -> Vec<u8> {
        match self {
            MotorChoice::One(m) => vec![*m],
            MotorChoice::AnyOf(list) => list.clone(),
            MotorChoice::Any => (1..=ROTOR_COUNT as u8).collect(),
        }
    }
}

impl Serialize for MotorChoice {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            MotorChoice::One(m) => s.serialize_u8(*m),
            MotorChoice::AnyOf(list) => list.serialize(s),
            MotorChoice::Any => s.serialize_str("any"),
        }
    }
}

impl<'de> Deserialize<'de> for MotorChoice {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MotorChoice;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a motor number 1..=8, a list of motor numbers, or \"any\"")
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<MotorChoice, E> {
                u8::try_from(v)
                    .map(MotorChoice::One)
                    .map_err(|_| E::custom(format!("motor must be 1..=8, got {v}")))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<MotorChoice, E> {
                u8::try_from(v)
                    .map(MotorChoice::One)
                    .map_err(|_| E::custom(format!("motor must be 1..=8, got {v}")))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<MotorChoice, E> {
                if v == "any" {
                    Ok(MotorChoice::Any)
                } else {
                    Err(E::custom(format!(
                        "motor must be 1..=8, a list of motors, or \"any\", got \"{v}\""
                    )))
                }
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<MotorChoice, A::Error> {
                let mut list = Vec::new();
                while let Some(m) = seq.next_element::<u8>()? {
                    list.push(m);
                }
                Ok(MotorChoice::AnyOf(list))
            }
        }
        d.deserialize_any(V)
    }
}

/// One actuator fault as the scenario file states it: from `t_s` on, motor `motor` fails in
/// `mode` — losing a fraction `loss` of its effectiveness (eq. 15), its propeller, or its
/// drive — and/or its speed carries Gaussian noise of `noise_sigma_rad_s`. Time, motor, loss
/// and mode may be drawn per flight ([`FaultSpec::draw`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// When the fault starts, s of simulation time (or `[a, b]`). It takes effect at the first
    /// frame boundary at or after this time.
    pub t_s: Drawn,
    /// Motor number 1..=8 (numbering of `docs/vehicle.md`), a list, or `"any"`.
    pub motor: MotorChoice,
    /// Effectiveness loss ε ∈ [0, 1] (or `[a, b]`): the rotor then gives (1 − ε) of its
    /// thrust and torque. Only for `mode = "effectiveness"`; the other modes are total.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<Drawn>,
    /// Standard deviation of white Gaussian noise added to the rotor's speed, rad/s, sampled
    /// once per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_sigma_rad_s: Option<f64>,
    /// How the rotor fails (default `effectiveness`; `"any"` draws one per flight).
    #[serde(default, skip_serializing_if = "is_default_mode")]
    pub mode: ModeChoice,
}

fn is_default_mode(m: &ModeChoice) -> bool {
    *m == ModeChoice::Effectiveness
}

/// A fault with everything fixed: what the plant applies and the metrics report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Fault {
    /// When the fault starts, s.
    pub t_s: f64,
    /// Motor number, 1..=8.
    pub motor: u8,
    /// Effectiveness loss ε ∈ [0, 1]; 1 for the total modes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Rotor speed noise σ, rad/s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_sigma_rad_s: Option<f64>,
    /// How the rotor fails.
    #[serde(default, skip_serializing_if = "FailureMode::is_effectiveness")]
    pub mode: FailureMode,
}

impl Fault {
    /// An effectiveness loss `loss` of `motor` at `t_s` (the paper's fault).
    pub fn loss(t_s: f64, motor: u8, loss: f64) -> Self {
        Self {
            t_s,
            motor,
            loss: Some(loss),
            noise_sigma_rad_s: None,
            mode: FailureMode::Effectiveness,
        }
    }

    /// First frame at which this fault is active.
    pub fn start_frame(&self) -> u64 {
        frame_at_or_after(self.t_s)
    }

    /// True when the fault takes away thrust (what an FDD should detect): an effectiveness
    /// loss above 0, or a total mode. Speed noise alone is a disturbance.
    pub fn removes_thrust(&self) -> bool {
        match self.mode {
            FailureMode::Effectiveness => self.loss.is_some_and(|l| l > 0.0),
            FailureMode::PropLoss | FailureMode::MotorStop => true,
        }
    }
}

impl From<Fault> for FaultSpec {
    fn from(f: Fault) -> Self {
        Self {
            t_s: Drawn::Fixed(f.t_s),
            motor: MotorChoice::One(f.motor),
            loss: f.loss.map(Drawn::Fixed),
            noise_sigma_rad_s: f.noise_sigma_rad_s,
            mode: match f.mode {
                FailureMode::Effectiveness => ModeChoice::Effectiveness,
                FailureMode::PropLoss => ModeChoice::PropLoss,
                FailureMode::MotorStop => ModeChoice::MotorStop,
            },
        }
    }
}

/// Where a fault's draws come from: a uniform number in [0, 1) per call.
pub trait UnitDraw {
    /// A uniform draw in [0, 1).
    fn unit(&mut self) -> f64;
}

impl FaultSpec {
    /// True when nothing is drawn (the fault is the same in every flight).
    pub fn is_fixed(&self) -> bool {
        matches!(self.t_s, Drawn::Fixed(_))
            && matches!(self.motor, MotorChoice::One(_))
            && !matches!(self.loss, Some(Drawn::Uniform { .. }))
            && self.mode != ModeChoice::Any
    }

    /// The fault of one flight. Draws (in this order, each only when the field is drawn):
    /// time, motor, mode, loss. A fixed fault draws nothing.
    pub fn draw(&self, rng: &mut impl UnitDraw) -> Fault {
        let value = |d: Drawn, rng: &mut dyn UnitDraw| match d {
            Drawn::Fixed(v) => v,
            Drawn::Uniform { low, high } => low + (high - low) * rng.unit(),
        };
        let t_s = value(self.t_s, rng);
        let motor = match &self.motor {
            MotorChoice::One(m) => *m,
            other => {
                let c = other.candidates();
                let k = ((rng.unit() * c.len() as f64) as usize).min(c.len() - 1);
                c[k]
            }
        };
        let mode = self.mode.fixed().unwrap_or_else(|| {
            let k = ((rng.unit() * 3.0) as usize).min(2);
            FailureMode::ALL[k]
        });
        let loss = match mode {
            FailureMode::Effectiveness => self.loss.map(|l| value(l, rng)),
            _ => Some(1.0),
        };
        Fault {
            t_s,
            motor,
            loss,
            noise_sigma_rad_s: self.noise_sigma_rad_s,
            mode,
        }
    }

    /// Checks the fault against a run of `duration_s`.
    pub fn validate(&self, duration_s: f64) -> Result<(), FieldError> {
        let run = Bound::closed(0.0, duration_s, "s");
        self.t_s.check(
            "t_s",
            run,
            &format!("must lie within the run, {}", run.describe()),
        )?;
        match &self.motor {
            MotorChoice::One(m) => check_motor("motor", *m)?,
            MotorChoice::AnyOf(list) => {
                if list.is_empty() {
                    return Err(FieldError::new("motor", "the list of motors is empty"));
                }
                check_int("motor", list.len() as u64, b::MOTOR_LIST_LEN).map_err(|e| {
                    FieldError::new("motor", format!("lists too many: {}", e.problem))
                })?;
                for (i, m) in list.iter().enumerate() {
                    check_motor(&format!("motor[{i}]"), *m)?;
                }
            }
            MotorChoice::Any => {}
        }
        let total_only = matches!(self.mode, ModeChoice::PropLoss | ModeChoice::MotorStop);
        if total_only && self.loss.is_some() {
            return Err(FieldError::new(
                "loss",
                format!(
                    "is only for mode = \"effectiveness\" (mode \"{}\" is a total loss)",
                    match self.mode {
                        ModeChoice::PropLoss => "prop-loss",
                        _ => "motor-stop",
                    }
                ),
            ));
        }
        if self.loss.is_none() && self.noise_sigma_rad_s.is_none() && !total_only {
            let needs = if self.mode == ModeChoice::Any {
                "mode = \"any\" needs `loss` (0..1, or [a, b]) for the effectiveness draws"
            } else {
                "needs `loss` (0..1), `noise_sigma_rad_s` (>= 0), or both"
            };
            return Err(FieldError::new("", needs));
        }
        if let Some(loss) = self.loss {
            loss.check(
                "loss",
                b::LOSS,
                &format!("must be within {}", b::LOSS.describe()),
            )?;
        }
        if let Some(sigma) = self.noise_sigma_rad_s {
            check("noise_sigma_rad_s", sigma, b::NOISE_SIGMA_RAD_S)?;
        }
        Ok(())
    }
}

fn check_motor(name: &str, m: u8) -> Result<(), FieldError> {
    check_int(name, m.into(), b::MOTOR)
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Seq(Vec<f64>);
    impl UnitDraw for Seq {
        fn unit(&mut self) -> f64 {
            self.0.remove(0)
        }
    }

    fn spec(text: &str) -> Result<FaultSpec, String> {
        #[derive(Deserialize)]
        struct W {
            f: FaultSpec,
        }
        toml::from_str::<W>(&format!("[f]\n{text}"))
            .map(|w| w.f)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn a_fixed_fault_draws_nothing_and_keeps_its_values() {
        let f = spec("t_s = 75.0\nmotor = 1\nloss = 0.2").unwrap();
        assert!(f.is_fixed());
        let d = f.draw(&mut Seq(vec![]));
        assert_eq!(d, Fault::loss(75.0, 1, 0.2));
    }

    #[test]
    fn drawn_fields_take_values_inside_their_ranges() {
        let f = spec("t_s = [10.0, 20.0]\nmotor = [2, 4, 6]\nloss = [0.5, 1.0]\nmode = \"any\"")
            .unwrap();
        assert!(!f.is_fixed());
        // t, motor, mode, loss
        let d = f.draw(&mut Seq(vec![0.5, 0.99, 0.1, 0.0]));
        assert_eq!(d.t_s, 15.0);
        assert_eq!(d.motor, 6);
        assert_eq!(d.mode, FailureMode::Effectiveness);
        assert_eq!(d.loss, Some(0.5));
        let d = f.draw(&mut Seq(vec![0.0, 0.0, 0.5]));
        assert_eq!(
            (d.motor, d.mode, d.loss),
            (2, FailureMode::PropLoss, Some(1.0))
        );
        let any = spec("t_s = 1.0\nmotor = \"any\"\nloss = 1.0").unwrap();
        assert_eq!(any.draw(&mut Seq(vec![0.999])).motor, 8);
    }

    #[test]
    fn bad_draws_are_refused_with_the_field() {
        let e = spec("t_s = 1.0\nmotor = \"all\"\nloss = 1.0").unwrap_err();
        assert!(e.contains("\"all\"") && e.contains("any"), "{e}");
        let f = spec("t_s = [5.0, 1.0]\nmotor = 1\nloss = 1.0").unwrap();
        let e = f.validate(10.0).unwrap_err();
        assert_eq!(e.field, "t_s");
        assert!(e.problem.contains("low <= high"), "{}", e.problem);
        let f = spec("t_s = 1.0\nmotor = [1, 9]\nloss = 1.0").unwrap();
        assert_eq!(f.validate(10.0).unwrap_err().field, "motor[1]");
        let f = spec("t_s = 1.0\nmotor = []\nloss = 1.0").unwrap();
        assert_eq!(f.validate(10.0).unwrap_err().field, "motor");
        let f = spec("t_s = 1.0\nmotor = 1\nloss = 0.5\nmode = \"prop-loss\"").unwrap();
        assert_eq!(f.validate(10.0).unwrap_err().field, "loss");
        let f = spec("t_s = 1.0\nmotor = 1\nmode = \"motor-stop\"").unwrap();
        assert!(f.validate(10.0).is_ok());
        let f = spec("t_s = 1.0\nmotor = 1\nnoise_sigma_rad_s = 1e308").unwrap();
        assert_eq!(f.validate(10.0).unwrap_err().field, "noise_sigma_rad_s");
        assert!(spec("t_s = [1.0, 2.0, 3.0]\nmotor = 1\nloss = 1.0").is_err());
        assert!(spec("t_s = 1.0\nmotor = 1\nmode = \"melt\"").is_err());
    }

    #[test]
    fn the_file_form_round_trips() {
        for text in [
            "t_s = 75.0\nmotor = 1\nloss = 0.2",
            "t_s = [1.0, 2.0]\nmotor = \"any\"\nmode = \"any\"\nloss = [0.2, 0.9]",
            "t_s = 3.0\nmotor = [1, 2]\nmode = \"motor-stop\"",
        ] {
            let f = spec(text).unwrap();
            let json = serde_json::to_string(&f).unwrap();
            assert_eq!(
                serde_json::from_str::<FaultSpec>(&json).unwrap(),
                f,
                "{json}"
            );
        }
    }
}
