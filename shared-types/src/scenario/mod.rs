//! The scenario file: what to fly, which method flies it, which faults strike and when.
//!
//! Scenarios are TOML, typed, with `deny_unknown_fields` everywhere: a misspelt key is an error
//! that names the key, never a silently ignored setting. [`Scenario::from_toml_str`] parses and
//! validates; a problem is reported as the field's path (`faults[1].motor`) and what is wrong.

use std::path::Path;

use octo_model::frame_at_or_after;
use octo_model::params::VehicleParams;
use octo_model::trajectory::{Trajectory, TrajectorySpec};
use serde::{Deserialize, Serialize};

pub mod bounds;
mod faults;
mod method;
mod runtime;
mod sections;
pub mod world;

pub use faults::{Drawn, FailureMode, Fault, FaultSpec, ModeChoice, MotorChoice, UnitDraw};
pub use method::Method;
pub use runtime::{DeadlinesConfig, StageFaultKind, StageFaultSpec, SupervisionConfig};
pub use sections::{MetricsConfig, OutputConfig};
pub use world::{Profile, WorldModel, WorldSpec};

/// What a flight stack is configured with of the world it flies in, beyond the nominal
/// vehicle: the controller needs both ([`Scenario::stage_world`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageWorld {
    /// Each rotor's nominal inertia, kg·m² (the world's `rotor.inertia_kg_m2`; 0 in the ideal
    /// world): the yaw loop's reaction compensator needs it.
    #[serde(default)]
    pub rotor_inertia_kg_m2: f64,
    /// True when the flight starts standing on its landing gear: the ground holds the vehicle
    /// up (`[world.ground] contact`) and the reference's first point is on it (z ≤ 0). The
    /// controller then flies a take-off phase first.
    #[serde(default)]
    pub starts_landed: bool,
    /// The motors' nominal torque limit, N·m (the world's `rotor.motor_torque_max_n_m`; 0: no
    /// limit): the FDD's motor model needs it to predict how fast a rotor can follow its
    /// command.
    #[serde(default)]
    pub motor_torque_max_n_m: f64,
    /// True when the ESCs brake actively (`rotor.esc_active_braking`): a rotor is slowed by its
    /// motor, not only by its drag.
    #[serde(default)]
    pub esc_active_braking: bool,
    /// Latency of the measured rotor speeds (ESC telemetry), frames
    /// (`sensors.rotor_speed_latency_frames`).
    #[serde(default)]
    pub rotor_speed_latency_frames: u32,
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
    /// Seed of every random draw of the flight (world, drawn faults, motor and sensor noise,
    /// turbulence). Default 0. A campaign replaces it with each flight's own seed.
    #[serde(default)]
    pub seed: u64,
    /// The reference to follow.
    pub trajectory: TrajectorySpec,
    /// Actuator faults, in any order; time, motor, loss and mode may be drawn per flight.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// The nominal vehicle (overrides of the reference values): what the stages know.
    #[serde(default)]
    pub vehicle: VehicleParams,
    /// The world only the plant sees: dispersion, wake, rotor inertia, wind, drag, sensors.
    /// Default: the ideal profile (everything off).
    #[serde(default, skip_serializing_if = "is_ideal")]
    pub world: WorldSpec,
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
    /// Controller settings over the shipped gains, key by key (`docs/scenarios.md`, "Stage
    /// settings"); checked when the flight is built.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<toml::Table>,
    /// FDD settings over the shipped detector settings, key by key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fdd: Option<toml::Table>,
}

fn is_ideal(w: &WorldSpec) -> bool {
    *w == WorldSpec::default()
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

/// A value out of range inside one section: the field (relative to the section) and the
/// problem. [`FieldError::within`] names the section.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldError {
    /// The field, relative to its section (empty: the section itself).
    pub field: String,
    /// What is wrong.
    pub problem: String,
}

impl FieldError {
    /// `field` has `problem`.
    pub fn new(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Self {
            field: field.into(),
            problem: problem.into(),
        }
    }

    /// The scenario error, the field named inside `section` (`world.sensors.position_sigma_m`).
    pub fn within(self, section: &str) -> ScenarioError {
        let field = if self.field.is_empty() {
            section.to_string()
        } else {
            format!("{section}.{}", self.field)
        };
        ScenarioError::Invalid {
            field,
            problem: self.problem,
        }
    }

    /// The scenario error for a top-level field.
    pub fn top(self) -> ScenarioError {
        ScenarioError::Invalid {
            field: self.field,
            problem: self.problem,
        }
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let bytes = std::fs::read(path).map_err(|source| ScenarioError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = valid.iter().filter(|b| **b == b'\n').count() + 1;
            let column = valid.iter().rev().take_while(|b| **b != b'\n').count() + 1;
            ScenarioError::Parse(format!(
                "in {}: not UTF-8 text: invalid byte at line {line}, column {column}",
                path.display()
            ))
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

    /// Checks every value's range, section by section; the error names the field and the
    /// problem. Called by the loaders; call it again after editing a scenario in code.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        self.validate_head().map_err(FieldError::top)?;
        self.trajectory
            .validate()
            .map_err(|(field, problem)| FieldError::new(field, problem).within("trajectory"))?;
        self.validate_extent().map_err(|e| e.within("trajectory"))?;
        bounds::check_int("faults", self.faults.len() as u64, bounds::faults::COUNT)
            .map_err(FieldError::top)?;
        for (i, f) in self.faults.iter().enumerate() {
            f.validate(self.duration_s)
                .map_err(|e| e.within(&format!("faults[{i}]")))?;
        }
        self.vehicle
            .validate()
            .map_err(|(field, problem)| FieldError::new(field, problem).within("vehicle"))?;
        self.world
            .resolve()
            .validate()
            .map_err(|e| e.within("world"))?;
        self.metrics.validate().map_err(|e| e.within("metrics"))?;
        let frames = self.frames();
        bounds::check_int(
            "stage_faults",
            self.stage_faults.len() as u64,
            bounds::runtime::STAGE_FAULT_COUNT,
        )
        .map_err(FieldError::top)?;
        for (i, f) in self.stage_faults.iter().enumerate() {
            f.validate(frames)
                .map_err(|e| e.within(&format!("stage_faults[{i}]")))?;
        }
        self.supervision
            .validate()
            .map_err(|e| e.within("supervision"))?;
        self.deadlines
            .validate()
            .map_err(|e| e.within("deadlines"))?;
        self.output.validate().map_err(|e| e.within("output"))?;
        Ok(())
    }

    /// The scenario's own fields: name and duration ([`bounds::top`]).
    fn validate_head(&self) -> Result<(), FieldError> {
        if self.name.trim().is_empty() {
            return Err(FieldError::new("name", "must not be empty"));
        }
        bounds::check_int(
            "name",
            self.name.chars().count() as u64,
            bounds::top::NAME_CHARS,
        )
        .map_err(|e| FieldError::new("name", format!("is too long: {}", e.problem)))?;
        if !self
            .name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.')
        {
            return Err(FieldError::new(
                "name",
                format!(
                    "may hold only letters, digits, '-', '_' and '.', got {:?}",
                    self.name
                ),
            ));
        }
        bounds::check("duration_s", self.duration_s, bounds::top::DURATION_S)
    }

    /// The reference stays within the bounds over the whole run: the helix's top (climb rate
    /// × duration) at most [`bounds::trajectory::ALTITUDE_M`]'s highest.
    fn validate_extent(&self) -> Result<(), FieldError> {
        let top = self.trajectory.top_altitude_m(self.duration_s);
        if let TrajectorySpec::Helix { .. } = self.trajectory
            && !bounds::trajectory::ALTITUDE_M.contains(top)
        {
            return Err(FieldError::new(
                "climb_rate_m_s",
                format!(
                    "climbs to {} m in duration_s; the reference's altitude must stay within {}",
                    bounds::show(top),
                    bounds::trajectory::ALTITUDE_M.describe()
                ),
            ));
        }
        Ok(())
    }

    /// The scenario cut (or stretched) to `duration_s` (the `--duration-s` override): the
    /// faults that cannot start before it are dropped, a drawn start time is cut to the run,
    /// and the result is validated again.
    pub fn with_duration_s(mut self, duration_s: f64) -> Result<Self, ScenarioError> {
        self.duration_s = duration_s;
        self.faults.retain(|f| f.t_s.bounds().0 <= duration_s);
        for f in &mut self.faults {
            if let Drawn::Uniform { high, .. } = &mut f.t_s {
                *high = high.min(duration_s);
            }
        }
        self.validate()?;
        Ok(self)
    }

    /// Number of frames the run steps.
    pub fn frames(&self) -> u64 {
        frame_at_or_after(self.duration_s)
    }

    /// What the stages know of this scenario's world ([`StageWorld`]).
    pub fn stage_world(&self) -> StageWorld {
        let world = self.world.resolve();
        StageWorld {
            rotor_inertia_kg_m2: world.rotor.inertia_kg_m2,
            motor_torque_max_n_m: world.rotor.motor_torque_max_n_m,
            esc_active_braking: world.rotor.esc_active_braking,
            rotor_speed_latency_frames: world.sensors.rotor_speed_latency_frames,
            starts_landed: world.ground.contact
                && Trajectory::new(self.trajectory).at(0.0).position_m[2] <= 0.0,
        }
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
    fn a_shorter_duration_drops_later_faults_and_a_bad_one_is_refused() {
        let s = Scenario::from_toml_str(
            "name = \"x\"\nduration_s = 400.0\n[trajectory]\nkind = \"helix\"\n\
             [[faults]]\nt_s = 75.0\nmotor = 1\nloss = 1.0\n\
             [[faults]]\nt_s = 150.0\nmotor = 5\nloss = 1.0\n",
        )
        .unwrap();
        let short = s.clone().with_duration_s(80.0).unwrap();
        assert_eq!(short.duration_s, 80.0);
        assert_eq!(short.faults.len(), 1);
        assert!(s.clone().with_duration_s(-1.0).is_err());
        assert!(s.with_duration_s(f64::NAN).is_err());
    }

    /// Each section validates itself and the error names the section's field in full.
    #[test]
    fn every_section_names_its_own_field() {
        let cases = [
            (
                "[world.sensors]\nattitude_sigma_rad = -1.0",
                "world.sensors.attitude_sigma_rad",
            ),
            (
                "[world]\nprofile = \"realistic\"\n[world.wind]\nspeed_max_m_s = 99.0",
                "world.wind.speed_max_m_s",
            ),
            ("[metrics]\nsettle_s = -2.0", "metrics.settle_s"),
            (
                "[output]\ntimeseries_every_frames = 0",
                "output.timeseries_every_frames",
            ),
            ("[deadlines]\nfdd_us = 1500.0", "deadlines.fdd_us"),
            ("[supervision]\nhang_frames = 3", "supervision.hang_frames"),
            (
                "[supervision]\nrestart_backoff_ms = -1.0",
                "supervision.restart_backoff_ms",
            ),
            (
                "[[stage_faults]]\nstage = \"fdd\"\nframe = 99999\nkind = \"nan\"",
                "stage_faults[0].frame",
            ),
            (
                "[[stage_faults]]\nstage = \"controller\"\nframe = 5\nkind = \"stall\"",
                "stage_faults[0].duration_ms",
            ),
        ];
        for (section, field) in cases {
            let e = error_of(&format!("{MINIMAL}\n{section}\n"));
            assert!(e.contains(&format!("field `{field}`")), "{section}: {e}");
        }
        let e = error_of(&MINIMAL.replace("kind = \"helix\"", "kind = \"helix\"\nradius_m = -1.0"));
        assert!(e.contains("field `trajectory.radius_m`"), "{e}");
        let hover = "name = \"h\"\nduration_s = 1.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, -1.0]\n";
        assert!(error_of(hover).contains("field `trajectory.position_m[2]`"));
        let e = error_of(&MINIMAL.replace("name = ", "name = \"bad name\" #"));
        assert!(e.contains("field `name`"), "{e}");
    }

    /// Proves every numeric field is bounded: an absurd but finite value (the issue's
    /// `position_sigma_m = 1e308`, a hover point 1e300 m away, …) is refused with the field's
    /// path and the allowed range.
    #[test]
    fn absurd_finite_values_are_refused_with_the_path_and_the_range() {
        let hover = |p: &str| {
            format!(
                "name = \"h\"\nduration_s = 1.0\n[trajectory]\nkind = \"hover\"\nposition_m = {p}\n"
            )
        };
        let cases: Vec<(String, &str, &str)> = vec![
            (
                format!("{MINIMAL}\n[world.sensors]\nposition_sigma_m = 1e308\n"),
                "world.sensors.position_sigma_m",
                "0..=10 m, got 1e308",
            ),
            (
                hover("[1e300, 0.0, 10.0]"),
                "trajectory.position_m[0]",
                "-10000..=10000 m, got 1e300",
            ),
            (
                hover("[0.0, 0.0, 1e300]"),
                "trajectory.position_m[2]",
                "0..=10000 m",
            ),
            (
                MINIMAL.replace(
                    "kind = \"helix\"",
                    "kind = \"helix\"\ncenter_m = [0.0, -1e12]",
                ),
                "trajectory.center_m[1]",
                "-10000..=10000 m",
            ),
            (
                MINIMAL
                    .replace("kind = \"helix\"", "kind = \"helix\"\nclimb_rate_m_s = 5.0")
                    .replace("10.0", "86400.0"),
                "trajectory.climb_rate_m_s",
                "0..=10000 m",
            ),
            (
                format!("{MINIMAL}\n[vehicle]\nmass_kg = 1e30\n"),
                "vehicle.mass_kg",
                "0.1..=100 kg",
            ),
            (
                format!("{MINIMAL}\n[world.wind]\nspeed_max_m_s = 1e9\n"),
                "world.wind.speed_max_m_s",
                "0..=30 m/s",
            ),
            (
                format!("{MINIMAL}\n[world.sensors]\nattitude_bias_walk_rad_sqrt_s = 1e10\n"),
                "world.sensors.attitude_bias_walk_rad_sqrt_s",
                "0..=0.1 rad/√s",
            ),
            (
                format!("{MINIMAL}\n[[faults]]\nt_s = 1.0\nmotor = 1\nnoise_sigma_rad_s = 1e300\n"),
                "faults[0].noise_sigma_rad_s",
                "0..=1000 rad/s",
            ),
            (
                format!("{MINIMAL}\n[metrics]\nsettle_s = 1e300\n"),
                "metrics.settle_s",
                "0..=3600 s",
            ),
            (
                format!("{MINIMAL}\n[supervision]\nhang_frames = 9223372036854775807\n"),
                "supervision.hang_frames",
                "10..=600000 frames, got 9223372036854775807",
            ),
            (
                format!("{MINIMAL}\n[supervision]\nmax_restarts = 4000000000\n"),
                "supervision.max_restarts",
                "0..=100 restarts",
            ),
            (
                format!("{MINIMAL}\n[output]\ntimeseries_every_frames = 4000000000\n"),
                "output.timeseries_every_frames",
                "1..=1000000 frames",
            ),
            (
                format!(
                    "{MINIMAL}\n[[stage_faults]]\nstage = \"fdd\"\nframe = 5\nkind = \"nan\"\nduration_ms = nan\n"
                ),
                "stage_faults[0].duration_ms",
                "0..=60000 ms",
            ),
            (
                MINIMAL.replace("\"t\"", &format!("\"{}\"", "n".repeat(65))),
                "name",
                "1..=64 characters",
            ),
            (
                format!(
                    "{MINIMAL}{}",
                    "\n[[faults]]\nt_s = 1.0\nmotor = 1\nloss = 0.5\n".repeat(65)
                ),
                "faults",
                "0..=64 faults, got 65",
            ),
        ];
        for (text, field, range) in &cases {
            let e = error_of(text);
            assert!(e.contains(&format!("field `{field}`")), "{field}: {e}");
            assert!(e.contains(range), "{field}: `{range}` not in: {e}");
        }
    }

    /// Proves docs/scenarios.md's "Bounds" table lists every bound: each path of
    /// [`bounds::LISTED`] on a row that gives its range.
    #[test]
    fn the_docs_list_every_bound() {
        let docs = include_str!("../../../docs/scenarios.md");
        let table = &docs[docs
            .find("## Bounds")
            .expect("docs/scenarios.md has ## Bounds")..];
        for (path, bound) in bounds::LISTED {
            let range = match bound {
                Ok(b) => b.describe(),
                Err(rule) => rule.to_string(),
            };
            assert!(
                table
                    .lines()
                    .any(|l| l.contains(&format!("`{path}`")) && l.contains(&range)),
                "docs/scenarios.md's bounds table has no row for `{path}` with `{range}`"
            );
        }
    }

    /// Proves a file that is not UTF-8 is refused with the position of the first bad byte.
    #[test]
    fn a_file_that_is_not_utf8_is_refused_with_the_position() {
        let dir = std::env::temp_dir().join(format!("octo-utf8-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let file = dir.join("bad.toml");
        std::fs::write(&file, b"name = \"x\"\nduration_s = 1\xff.0\n").unwrap();
        let e = Scenario::load(&file).unwrap_err().to_string();
        assert!(e.contains("line 2, column 15"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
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
        let f = Fault::loss(75.0, 1, 1.0);
        assert_eq!(f.start_frame(), 75_000);
        let f = Fault { t_s: 0.0105, ..f };
        assert_eq!(f.start_frame(), 11);
    }

    #[test]
    fn a_shorter_duration_cuts_drawn_start_times() {
        let s = Scenario::from_toml_str(&format!(
            "{MINIMAL}\n[[faults]]\nt_s = [2.0, 9.0]\nmotor = \"any\"\nloss = 1.0\n\
             [[faults]]\nt_s = [6.0, 9.0]\nmotor = 1\nloss = 1.0\n"
        ))
        .unwrap();
        let short = s.with_duration_s(5.0).unwrap();
        assert_eq!(short.faults.len(), 1);
        assert_eq!(short.faults[0].t_s.bounds(), (2.0, 5.0));
    }
}
