//! The scenario file: what to fly, which method flies it, which faults strike and when.
//!
//! Scenarios are TOML, typed, with `deny_unknown_fields` everywhere: a misspelt key is an error
//! that names the key, never a silently ignored setting. [`Scenario::from_toml_str`] parses and
//! validates; a problem is reported as the field's path (`faults[1].motor`) and what is wrong.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::messages::Stage;
use octo_model::frame_at_or_after;
use octo_model::params::VehicleParams;
use octo_model::trajectory::TrajectorySpec;
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

/// Control method flying the scenario (`docs/results.md`, "The five methods").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// PID baseline: PD position loop, PID on altitude and attitude, fixed allocation.
    Pid,
    /// Passive FTC: PD position loop, super-twisting sliding mode on z, φ, θ, ψ, fixed
    /// allocation.
    #[default]
    Sta,
    /// Active FTC, online: PID position loop, PD inner loop, Thau-observer FDD, weighted
    /// pseudo-inverse reallocation (eq. 28).
    AftcOnline,
    /// Active FTC, offline: as `aftc-online` but the allocation comes from the precomputed
    /// table of every failed-motor subset (eq. 26 solved with bounds).
    AftcOffline,
    /// Hybrid FTC: PD position loop, STA inner loop, Thau-observer FDD and saturation-aware
    /// reallocation.
    Hybrid,
}

impl Method {
    /// Every method, in the order tables list them.
    pub const ALL: [Method; 5] = [
        Method::Pid,
        Method::Sta,
        Method::AftcOnline,
        Method::AftcOffline,
        Method::Hybrid,
    ];

    /// The name used in scenario files, on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Method::Pid => "pid",
            Method::Sta => "sta",
            Method::AftcOnline => "aftc-online",
            Method::AftcOffline => "aftc-offline",
            Method::Hybrid => "hybrid",
        }
    }

    /// True for the methods that run the FDD observer.
    pub fn has_fdd(self) -> bool {
        matches!(
            self,
            Method::AftcOnline | Method::AftcOffline | Method::Hybrid
        )
    }
}

impl std::fmt::Display for Method {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One actuator fault: from `t_s` on, motor `motor` loses a fraction `loss` of its
/// effectiveness (eq. 15) and/or its speed carries Gaussian noise of `noise_sigma_rad_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// When the fault starts, s of simulation time. It takes effect at the first frame boundary
    /// at or after this time.
    pub t_s: f64,
    /// Motor number, 1..=8 (numbering of `docs/vehicle.md`).
    pub motor: u8,
    /// Effectiveness loss ε ∈ [0, 1]: the rotor then gives (1 − ε) of its thrust and torque.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Standard deviation of white Gaussian noise added to the rotor's speed, rad/s, sampled
    /// once per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_sigma_rad_s: Option<f64>,
}

impl FaultSpec {
    /// First frame at which this fault is active.
    pub fn start_frame(&self) -> u64 {
        frame_at_or_after(self.t_s)
    }
}

/// Optional measurement noise on the state the plant publishes. All default to 0 (off).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SensorNoise {
    /// Position noise σ, m.
    pub position_sigma_m: f64,
    /// Velocity noise σ, m/s.
    pub velocity_sigma_m_s: f64,
    /// Attitude noise σ, rad.
    pub attitude_sigma_rad: f64,
    /// Angular-rate noise σ (body and Euler rates), rad/s.
    pub rate_sigma_rad_s: f64,
    /// Rotor speed measurement noise σ, rad/s.
    pub rotor_speed_sigma_rad_s: f64,
}

impl SensorNoise {
    /// True when any noise is configured.
    pub fn any(&self) -> bool {
        self.position_sigma_m > 0.0
            || self.velocity_sigma_m_s > 0.0
            || self.attitude_sigma_rad > 0.0
            || self.rate_sigma_rad_s > 0.0
            || self.rotor_speed_sigma_rad_s > 0.0
    }
}

/// How the metrics (`docs/cli.md`, "The summary") are computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    /// Tracking metrics ignore the first `settle_s` seconds (the take-off transient), s.
    /// Default 5.
    pub settle_s: f64,
    /// Smallest recovery band, m. Default 0.005. See [`crate::metrics`] for the rule.
    pub recovery_band_m: f64,
    /// The band is also at least this factor times the largest error in the
    /// `pre_fault_window_s` before the fault. Default 2.
    pub recovery_band_factor: f64,
    /// Length of the pre-fault window, s. Default 5.
    pub pre_fault_window_s: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            settle_s: 5.0,
            recovery_band_m: 0.005,
            recovery_band_factor: 2.0,
            pre_fault_window_s: 5.0,
        }
    }
}

/// What a run writes besides its summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Write one time-series row every this many frames. Default 10 (100 Hz).
    pub timeseries_every_frames: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            timeseries_every_frames: 10,
        }
    }
}

/// What an injected stage fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageFaultKind {
    /// The stage publishes NaN in its output of that frame.
    Nan,
    /// The stage sleeps `duration_ms` before handling that frame.
    Stall,
    /// The stage's process exits when it reaches that frame.
    Exit,
}

/// A fault injected into a stage of the multi-process runtime, for testing deadline logic and
/// sample validation. The in-process simulator ignores these.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageFaultSpec {
    /// The stage.
    pub stage: Stage,
    /// The frame.
    pub frame: u64,
    /// What happens.
    pub kind: StageFaultKind,
    /// Length of a stall, ms.
    #[serde(default)]
    pub duration_ms: f64,
}

/// Per-stage deadlines of real-time runs, µs after the frame's state was published. A stage
/// whose output of frame k is not published by its deadline is charged a deadline miss; the
/// allocator only when its inputs were on time (its lateness then is its own).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeadlinesConfig {
    /// Controller's virtual input. Default 400.
    pub controller_us: f64,
    /// FDD's fault estimate. Default 400.
    pub fdd_us: f64,
    /// Allocator's motor command. Default 800 (the plant needs it before the next 1 ms tick).
    pub allocator_us: f64,
}

impl Default for DeadlinesConfig {
    fn default() -> Self {
        Self {
            controller_us: 400.0,
            fdd_us: 400.0,
            allocator_us: 800.0,
        }
    }
}

/// How the supervisor treats failing services in multi-process runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisionConfig {
    /// Restarts allowed per service (the plant is never restarted: it is fail-stop).
    /// Default 3.
    pub max_restarts: u32,
    /// Wait before the first restart, ms; doubled for each further restart of the same
    /// service. Default 20.
    pub restart_backoff_ms: f64,
    /// A service that is behind the plant and has published nothing for this long (ms, i.e.
    /// frames of wall-clock time) is taken as hung, killed and restarted. Default 250.
    pub hang_frames: u64,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            max_restarts: 3,
            restart_backoff_ms: 20.0,
            hang_frames: 250,
        }
    }
}

/// A complete scenario.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name used in run folders and summaries.
    pub name: String,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Method; the command line's `--method` overrides it. Default `sta`.
    #[serde(default)]
    pub method: Method,
    /// Seed of every random draw in the run (motor and sensor noise). Default 0.
    #[serde(default)]
    pub seed: u64,
    /// The reference to follow.
    pub trajectory: TrajectorySpec,
    /// Actuator faults, in any order.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// Vehicle parameter overrides.
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// Measurement noise (off by default).
    #[serde(default)]
    pub sensors: SensorNoise,
    /// Metric settings.
    #[serde(default)]
    pub metrics: MetricsConfig,
    /// Output settings.
    #[serde(default)]
    pub output: OutputConfig,
    /// Supervision of multi-process runs.
    #[serde(default)]
    pub supervision: SupervisionConfig,
    /// Per-stage deadlines of real-time runs.
    #[serde(default)]
    pub deadlines: DeadlinesConfig,
    /// Faults injected into the multi-process runtime's stages (tests only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_faults: Vec<StageFaultSpec>,
}

/// Why a scenario was refused. Nothing is started when loading fails.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("cannot read scenario file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key, or a value of the wrong type. The message
    /// names the key and its line.
    #[error("{0}")]
    Parse(String),
    /// A value is out of range.
    #[error("invalid scenario: field `{field}` {problem}")]
    Invalid { field: String, problem: String },
}

fn invalid(field: impl Into<String>, problem: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.into(),
        problem: problem.into(),
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text).map_err(|e| match e {
            ScenarioError::Parse(msg) => {
                ScenarioError::Parse(format!("in {}: {}", path.display(), msg.trim_end()))
            }
            other => other,
        })
    }

    /// Parses and validates a scenario from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ScenarioError> {
        let scenario: Scenario =
            toml::from_str(text).map_err(|e| ScenarioError::Parse(e.to_string()))?;
        scenario.validate()?;
        Ok(scenario)
    }

    /// Checks every value's range. Called by the loaders; call it again after editing a
    /// scenario in code.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.trim().is_empty() {
            return Err(invalid("name", "must not be empty"));
        }
        if !self
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
        {
            return Err(invalid(
                "name",
                format!(
                    "may hold only letters, digits, '-', '_' and '.', got {:?}",
                    self.name
                ),
            ));
        }
        if !(self.duration_s.is_finite() && self.duration_s >= FRAME_PERIOD_S) {
            return Err(invalid(
                "duration_s",
                format!(
                    "must be at least one frame (0.001 s), got {}",
                    self.duration_s
                ),
            ));
        }
        if self.duration_s > 86_400.0 {
            return Err(invalid(
                "duration_s",
                format!("must be at most 86400 s, got {}", self.duration_s),
            ));
        }
        match self.trajectory {
            TrajectorySpec::Helix {
                radius_m,
                center_m,
                angular_rate_rad_s,
                climb_rate_m_s,
            } => {
                let values = [
                    ("trajectory.radius_m", radius_m),
                    ("trajectory.center_m[0]", center_m[0]),
                    ("trajectory.center_m[1]", center_m[1]),
                    ("trajectory.angular_rate_rad_s", angular_rate_rad_s),
                    ("trajectory.climb_rate_m_s", climb_rate_m_s),
                ];
                for (field, v) in values {
                    if !v.is_finite() {
                        return Err(invalid(field, format!("must be finite, got {v}")));
                    }
                }
                if radius_m < 0.0 {
                    return Err(invalid(
                        "trajectory.radius_m",
                        format!("must be >= 0, got {radius_m}"),
                    ));
                }
                if climb_rate_m_s < 0.0 {
                    return Err(invalid(
                        "trajectory.climb_rate_m_s",
                        format!(
                            "must be >= 0 (the helix starts on the ground), got {climb_rate_m_s}"
                        ),
                    ));
                }
            }
            TrajectorySpec::Hover { position_m } => {
                for (i, v) in position_m.iter().enumerate() {
                    if !v.is_finite() {
                        return Err(invalid(
                            format!("trajectory.position_m[{i}]"),
                            format!("must be finite, got {v}"),
                        ));
                    }
                }
                if position_m[2] < 0.0 {
                    return Err(invalid(
                        "trajectory.position_m[2]",
                        format!("is below the ground (z up), got {}", position_m[2]),
                    ));
                }
            }
        }
        for (i, f) in self.faults.iter().enumerate() {
            let field = |name: &str| format!("faults[{i}].{name}");
            if !(f.t_s.is_finite() && f.t_s >= 0.0 && f.t_s <= self.duration_s) {
                return Err(invalid(
                    field("t_s"),
                    format!(
                        "must lie within the run, 0..={} s, got {}",
                        self.duration_s, f.t_s
                    ),
                ));
            }
            if !(1..=ROTOR_COUNT as u8).contains(&f.motor) {
                return Err(invalid(
                    field("motor"),
                    format!("must be 1..=8, got {}", f.motor),
                ));
            }
            if f.loss.is_none() && f.noise_sigma_rad_s.is_none() {
                return Err(invalid(
                    format!("faults[{i}]"),
                    "needs `loss` (0..1) or `noise_sigma_rad_s` (>= 0), or both",
                ));
            }
            if let Some(loss) = f.loss
                && !(loss.is_finite() && (0.0..=1.0).contains(&loss))
            {
                return Err(invalid(
                    field("loss"),
                    format!("must be within 0..=1, got {loss}"),
                ));
            }
            if let Some(sigma) = f.noise_sigma_rad_s
                && !(sigma.is_finite() && sigma >= 0.0)
            {
                return Err(invalid(
                    field("noise_sigma_rad_s"),
                    format!("must be >= 0, got {sigma}"),
                ));
            }
        }
        self.vehicle
            .validate()
            .map_err(|(name, problem)| invalid(format!("vehicle.{name}"), problem))?;
        let s = &self.sensors;
        for (name, v) in [
            ("sensors.position_sigma_m", s.position_sigma_m),
            ("sensors.velocity_sigma_m_s", s.velocity_sigma_m_s),
            ("sensors.attitude_sigma_rad", s.attitude_sigma_rad),
            ("sensors.rate_sigma_rad_s", s.rate_sigma_rad_s),
            ("sensors.rotor_speed_sigma_rad_s", s.rotor_speed_sigma_rad_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(name, format!("must be >= 0, got {v}")));
            }
        }
        let m = &self.metrics;
        for (name, v) in [
            ("metrics.settle_s", m.settle_s),
            ("metrics.recovery_band_m", m.recovery_band_m),
            ("metrics.recovery_band_factor", m.recovery_band_factor),
            ("metrics.pre_fault_window_s", m.pre_fault_window_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(invalid(name, format!("must be >= 0, got {v}")));
            }
        }
        for (i, f) in self.stage_faults.iter().enumerate() {
            if f.frame >= self.frames() {
                return Err(invalid(
                    format!("stage_faults[{i}].frame"),
                    format!(
                        "must be below the run's {} frames, got {}",
                        self.frames(),
                        f.frame
                    ),
                ));
            }
            if f.kind == StageFaultKind::Stall
                && !(f.duration_ms.is_finite() && f.duration_ms > 0.0 && f.duration_ms <= 60_000.0)
            {
                return Err(invalid(
                    format!("stage_faults[{i}].duration_ms"),
                    format!(
                        "a stall needs 0 < duration_ms <= 60000, got {}",
                        f.duration_ms
                    ),
                ));
            }
        }
        if !(self.supervision.restart_backoff_ms.is_finite()
            && (0.0..=10_000.0).contains(&self.supervision.restart_backoff_ms))
        {
            return Err(invalid(
                "supervision.restart_backoff_ms",
                format!(
                    "must be within 0..=10000, got {}",
                    self.supervision.restart_backoff_ms
                ),
            ));
        }
        let d = &self.deadlines;
        for (name, v) in [
            ("deadlines.controller_us", d.controller_us),
            ("deadlines.fdd_us", d.fdd_us),
            ("deadlines.allocator_us", d.allocator_us),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return Err(invalid(
                    name,
                    format!("must be within the 1 ms frame, 0 < value <= 1000 µs, got {v}"),
                ));
            }
        }
        if self.supervision.hang_frames < 10 {
            return Err(invalid(
                "supervision.hang_frames",
                format!("must be at least 10, got {}", self.supervision.hang_frames),
            ));
        }
        if self.output.timeseries_every_frames == 0 {
            return Err(invalid(
                "output.timeseries_every_frames",
                "must be at least 1",
            ));
        }
        Ok(())
    }

    /// Number of frames the run steps.
    pub fn frames(&self) -> u64 {
        frame_at_or_after(self.duration_s)
    }

    /// The faults sorted by start time (stable: equal times keep file order).
    pub fn faults_by_time(&self) -> Vec<FaultSpec> {
        let mut faults = self.faults.clone();
        faults.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        faults
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
        name = "t"
        duration_s = 10.0
        [trajectory]
        kind = "helix"
    "#;

    #[test]
    fn minimal_scenario_takes_the_defaults() {
        let s = Scenario::from_toml_str(MINIMAL).unwrap();
        assert_eq!(s.method, Method::Sta);
        assert_eq!(s.trajectory, TrajectorySpec::paper_helix());
        assert_eq!(s.vehicle, VehicleParams::default());
        assert_eq!(s.frames(), 10_000);
    }

    #[test]
    fn partial_vehicle_table_overrides_only_what_it_names() {
        let s = Scenario::from_toml_str(&format!("{MINIMAL}\n[vehicle]\nmass_kg = 2.5\n")).unwrap();
        assert_eq!(s.vehicle.mass_kg, 2.5);
        assert_eq!(
            s.vehicle.arm_length_m,
            VehicleParams::default().arm_length_m
        );
    }

    fn error_of(text: &str) -> String {
        Scenario::from_toml_str(text).unwrap_err().to_string()
    }

    #[test]
    fn unknown_keys_are_named() {
        let e = error_of(&format!("{MINIMAL}\n[vehicle]\nmass = 2.5\n"));
        assert!(e.contains("unknown field `mass`"), "{e}");
        let e = error_of(&MINIMAL.replace("kind = \"helix\"", "kind = \"helix\"\nradius = 3.0"));
        assert!(e.contains("radius"), "{e}");
        let e = error_of(&format!("sed = 3\n{MINIMAL}"));
        assert!(e.contains("unknown field `sed`"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_the_field_and_the_problem() {
        let fault = |body: &str| format!("{MINIMAL}\n[[faults]]\n{body}\n");
        let e = error_of(&fault("t_s = 1.0\nmotor = 9\nloss = 1.0"));
        assert!(e.contains("faults[0].motor") && e.contains("1..=8"), "{e}");
        let e = error_of(&fault("t_s = 1.0\nmotor = 2\nloss = 2.0"));
        assert!(e.contains("faults[0].loss"), "{e}");
        let e = error_of(&fault("t_s = 11.0\nmotor = 2\nloss = 1.0"));
        assert!(e.contains("faults[0].t_s"), "{e}");
        let e = error_of(&fault("t_s = 1.0\nmotor = 2"));
        assert!(e.contains("faults[0]") && e.contains("loss"), "{e}");
        let e = error_of(&MINIMAL.replace("10.0", "-1.0"));
        assert!(e.contains("duration_s"), "{e}");
        let e = error_of(&format!("{MINIMAL}\n[vehicle]\nmass_kg = 0.0\n"));
        assert!(e.contains("vehicle.mass_kg"), "{e}");
        let e = error_of(&MINIMAL.replace("\"helix\"", "\"spiral\""));
        assert!(e.contains("spiral"), "{e}");
        let e = error_of("name = \"x\"\nduration_s = 1.0\n");
        assert!(e.contains("trajectory"), "{e}");
    }

    #[test]
    fn method_names_round_trip() {
        for m in Method::ALL {
            let text = format!("method = \"{m}\"\n{MINIMAL}");
            assert_eq!(Scenario::from_toml_str(&text).unwrap().method, m);
        }
        assert!(error_of(&format!("method = \"lqr\"\n{MINIMAL}")).contains("lqr"));
    }

    #[test]
    fn fault_start_frames_round_up_to_a_frame_boundary() {
        let f = FaultSpec {
            t_s: 75.0,
            motor: 1,
            loss: Some(1.0),
            noise_sigma_rad_s: None,
        };
        assert_eq!(f.start_frame(), 75_000);
        let f = FaultSpec { t_s: 0.0105, ..f };
        assert_eq!(f.start_frame(), 11);
    }
}
