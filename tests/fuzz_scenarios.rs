//! Property tests of the scenario parser and its validation: the shipped scenario files
//! (`launch/scenarios/`, `launch/campaigns/`), mutated — values replaced by random and extreme
//! numbers, keys deleted, renamed or duplicated, text truncated, random bytes inserted.
//!
//! - The parser never panics; every refusal names a field (`field `…``) or a position in the
//!   file (`line L, column C`); every accepted scenario is within its bounds, builds a plant
//!   and an allocator, and flies a few frames with a finite state.
//! - End to end: `octo sim` and `octo run` refuse a mutated file that the parser refuses with
//!   exit 2 and write nothing.
//!
//! Cases: `PROPTEST_CASES` (default 256 for the parser, 12 for the end-to-end property);
//! `launch/fuzz.sh MINUTES` runs them longer with fresh seeds.

use std::path::PathBuf;

use octo_allocator::stage::AllocatorStage;
use octo_plant::Plant;
use octo_tests::{octo, scratch, workspace_root};
use proptest::prelude::*;
use shared_types::scenario::{Scenario, ScenarioError};

use octo_tests::{proptest_cases as cases, proptest_config as config};

/// Every shipped scenario file's text.
fn seeds() -> &'static [String] {
    static SEEDS: std::sync::OnceLock<Vec<String>> = std::sync::OnceLock::new();
    SEEDS.get_or_init(|| {
        let mut files: Vec<PathBuf> = ["launch/scenarios", "launch/campaigns"]
            .iter()
            .flat_map(|d| std::fs::read_dir(workspace_root().join(d)).expect("scenario folder"))
            .map(|e| e.expect("folder entry").path())
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        files.sort();
        let texts: Vec<String> = files
            .iter()
            .map(|p| std::fs::read_to_string(p).expect("scenario text"))
            .filter(|t| Scenario::from_toml_str(t).is_ok())
            .collect();
        assert!(texts.len() >= 4, "too few valid seed scenarios: {files:?}");
        texts
    })
}

/// Numbers that break naive checks, as TOML writes them.
const EXTREMES: &[&str] = &[
    "1e308",
    "-1e308",
    "1e300",
    "-1e300",
    "nan",
    "-nan",
    "inf",
    "-inf",
    "0",
    "-0.0",
    "5e-324",
    "2.2250738585072014e-308",
    "9223372036854775807",
    "-9223372036854775808",
    "4294967296",
    "-1",
    "1e-300",
    "86400.001",
    "65",
    "9",
];

/// Keys a mutation can add (every section's), to reach the validation of every field.
const KEYS: &[(&str, &str)] = &[
    ("", "duration_s"),
    ("", "seed"),
    ("trajectory", "radius_m"),
    ("trajectory", "angular_rate_rad_s"),
    ("trajectory", "climb_rate_m_s"),
    ("vehicle", "mass_kg"),
    ("vehicle", "gravity_m_s2"),
    ("vehicle", "arm_length_m"),
    ("vehicle", "thrust_coefficient_n_s2_rad2"),
    ("vehicle", "drag_coefficient_n_m_s2_rad2"),
    ("vehicle", "rotor_speed_min_rad_s"),
    ("vehicle", "rotor_speed_max_rad_s"),
    ("vehicle", "motor_time_constant_up_s"),
    ("world.dispersion", "mass_frac"),
    ("world.dispersion", "com_offset_max_m"),
    ("world.coaxial", "lower_loss_at_hover"),
    ("world.rotor", "inertia_kg_m2"),
    ("world.wind", "speed_max_m_s"),
    ("world.wind", "turbulence_w20_m_s"),
    ("world.wind", "gust_count"),
    ("world.wind", "gust_duration_max_s"),
    ("world.drag", "air_density_kg_m3"),
    ("world.rotor", "motor_torque_max_n_m"),
    ("world.aero", "rotor_drag_hover_1_s"),
    ("world.ground", "static_deflection_m"),
    ("world.ground", "touchdown_speed_max_m_s"),
    ("world.ground", "strike_tilt_rad"),
    ("world.sensors", "position_correlation_s"),
    ("world.sensors", "position_sigma_m"),
    ("world.sensors", "attitude_bias_walk_rad_sqrt_s"),
    ("world.sensors", "rotor_speed_latency_frames"),
    ("metrics", "settle_s"),
    ("metrics", "recovery_peak_fraction"),
    ("output", "timeseries_every_frames"),
    ("deadlines", "allocator_us"),
    ("supervision", "max_restarts"),
    ("supervision", "hang_frames"),
    ("supervision", "restart_backoff_ms"),
];

/// One edit of a scenario file.
#[derive(Debug, Clone)]
enum Mutation {
    /// Replace the value of line `line` (modulo the line count) by `value`.
    Value { line: usize, value: String },
    /// Delete a line.
    Delete { line: usize },
    /// Rename the key of a line (a character replaced or appended).
    Rename { line: usize, at: usize, with: char },
    /// Write a line twice.
    Duplicate { line: usize },
    /// Cut the text after `at` characters (modulo its length).
    Truncate { at: usize },
    /// Insert characters at `at`.
    Insert { at: usize, text: String },
    /// Set one key of a section (replacing it, adding it to the section, or adding the
    /// section) to a value.
    Append { key: usize, value: String },
    /// Append a hover trajectory or a fault with a random number in it.
    Fault {
        t_s: String,
        motor: String,
        loss: String,
    },
}

fn number() -> impl Strategy<Value = String> {
    prop_oneof![
        6 => proptest::sample::select(EXTREMES).prop_map(str::to_string),
        3 => any::<f64>().prop_map(|v| format!("{v:?}")),
        2 => any::<i64>().prop_map(|v| v.to_string()),
        2 => (0u32..100).prop_map(|v| v.to_string()),
        4 => (-100.0..100.0f64).prop_map(|v| format!("{v:?}")),
        2 => proptest::sample::select(vec![
            "\"text\"",
            "[1.0, 2.0, 3.0]",
            "[0.0, 1e300]",
            "{ a = 1 }",
            "true",
            "1979-05-27T07:32:00Z",
        ])
        .prop_map(str::to_string),
    ]
}

fn mutation() -> impl Strategy<Value = Mutation> {
    let line = 0..200usize;
    prop_oneof![
        6 => (line.clone(), number()).prop_map(|(line, value)| Mutation::Value { line, value }),
        1 => line.clone().prop_map(|line| Mutation::Delete { line }),
        1 => (line.clone(), 0..40usize, any::<char>())
            .prop_map(|(line, at, with)| Mutation::Rename { line, at, with }),
        1 => line.clone().prop_map(|line| Mutation::Duplicate { line }),
        1 => any::<usize>().prop_map(|at| Mutation::Truncate { at }),
        1 => (any::<usize>(), proptest::collection::vec(any::<char>(), 1..8))
            .prop_map(|(at, c)| Mutation::Insert { at, text: c.into_iter().collect() }),
        8 => (0..KEYS.len(), number()).prop_map(|(key, value)| Mutation::Append { key, value }),
        2 => (number(), prop_oneof![number(), Just("\"any\"".to_string()), Just("[1, 300]".to_string())], number())
            .prop_map(|(t_s, motor, loss)| Mutation::Fault { t_s, motor, loss }),
    ]
}

/// Sets `name = value` in `[section]` ("": the top level): replaces the key where the section
/// has it, else adds it to the section, else adds the section.
fn set_key(lines: &mut Vec<String>, section: &str, name: &str, value: &str) {
    let is_header = |l: &str| l.trim_start().starts_with('[');
    let start = if section.is_empty() {
        Some(0)
    } else {
        lines
            .iter()
            .position(|l| l.trim() == format!("[{section}]"))
            .map(|i| i + 1)
    };
    let Some(start) = start else {
        lines.push(format!("[{section}]"));
        lines.push(format!("{name} = {value}"));
        return;
    };
    let end = (start..lines.len())
        .find(|&i| is_header(&lines[i]))
        .unwrap_or(lines.len());
    let line = format!("{name} = {value}");
    match (start..end).find(|&i| lines[i].split('=').next().map(str::trim) == Some(name)) {
        Some(i) => lines[i] = line,
        None => lines.insert(start, line),
    }
}

fn apply(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    let pick = |line: usize, lines: &Vec<String>| line % lines.len().max(1);
    match m {
        Mutation::Value { line, value } => {
            // The `line`-th line holding `=` (modulo their number).
            let with_eq: Vec<usize> = (0..lines.len())
                .filter(|&i| lines[i].contains('='))
                .collect();
            if let Some(&i) = with_eq.get(line % with_eq.len().max(1)) {
                let key = lines[i].split('=').next().unwrap_or("").to_string();
                lines[i] = format!("{key}= {value}");
            }
        }
        Mutation::Delete { line } => {
            if !lines.is_empty() {
                let i = pick(*line, &lines);
                lines.remove(i);
            }
        }
        Mutation::Rename { line, at, with } => {
            if !lines.is_empty() {
                let i = pick(*line, &lines);
                let mut chars: Vec<char> = lines[i].chars().collect();
                let key_len = chars.iter().position(|c| *c == '=').unwrap_or(chars.len());
                if key_len == 0 || *at >= key_len {
                    chars.insert(key_len.min(chars.len()), *with);
                } else {
                    chars[*at] = *with;
                }
                lines[i] = chars.into_iter().collect();
            }
        }
        Mutation::Duplicate { line } => {
            if !lines.is_empty() {
                let i = pick(*line, &lines);
                let copy = lines[i].clone();
                lines.insert(i, copy);
            }
        }
        Mutation::Truncate { at } => {
            let chars: Vec<char> = text.chars().collect();
            return chars[..at % (chars.len() + 1)].iter().collect();
        }
        Mutation::Insert { at, text: inserted } => {
            let mut chars: Vec<char> = text.chars().collect();
            let at = at % (chars.len() + 1);
            chars.splice(at..at, inserted.chars());
            return chars.into_iter().collect();
        }
        Mutation::Append { key, value } => {
            let (section, name) = KEYS[*key];
            set_key(&mut lines, section, name, value);
        }
        Mutation::Fault { t_s, motor, loss } => {
            lines.push(format!(
                "[[faults]]\nt_s = {t_s}\nmotor = {motor}\nloss = {loss}"
            ));
        }
    }
    lines.join("\n") + "\n"
}

fn mutated() -> impl Strategy<Value = String> {
    (
        0..seeds().len(),
        proptest::collection::vec(mutation(), 1..4),
    )
        .prop_map(|(seed, ms)| {
            ms.iter()
                .fold(seeds()[seed].clone(), |text, m| apply(&text, m))
        })
}

/// True when `message` names a field or a position in the file.
fn names_a_field_or_a_position(e: &ScenarioError) -> bool {
    let message = e.to_string();
    match e {
        ScenarioError::Invalid { field, .. } => {
            !field.is_empty() && message.contains(&format!("field `{field}`"))
        }
        ScenarioError::Parse(_) => message.contains("line ") && message.contains("column "),
        ScenarioError::Read { .. } => false,
    }
}

/// An accepted scenario is sound: validation holds, and its plant and allocator build and fly
/// a few frames at hover with a finite state.
fn fly_a_little(s: &Scenario) -> Result<(), TestCaseError> {
    prop_assert!(s.validate().is_ok());
    let mut plant = Plant::for_scenario(s)
        .map_err(|e| TestCaseError::fail(format!("an accepted scenario's plant fails: {e}")))?;
    let mut allocator = AllocatorStage::for_method(s.method, &s.vehicle)
        .map_err(|e| TestCaseError::fail(format!("an accepted scenario's allocator fails: {e}")))?;
    let weight = s.vehicle.mass_kg * s.vehicle.gravity_m_s2;
    for _ in 0..5 {
        let cmd = allocator.allocate(weight, &[0.0; 3], &Default::default());
        prop_assert!(cmd.iter().all(|w| w.is_finite()), "{cmd:?}");
        plant.step(&cmd);
        prop_assert!(
            plant.state_array().iter().all(|x| x.is_finite()),
            "{:?}",
            plant.state_array()
        );
        let y = plant.measure();
        prop_assert!(y.position_m.iter().all(|x| x.is_finite()));
    }
    Ok(())
}

/// Any characters, or printable ASCII with newlines and TOML's punctuation.
fn random_text() -> impl Strategy<Value = String> {
    prop_oneof![
        proptest::collection::vec(any::<char>(), 0..64).prop_map(|c| c.into_iter().collect()),
        proptest::collection::vec(
            proptest::sample::select(&b" \n=[]{}\",.#'-_0123456789aeinrstxyz"[..]),
            0..200
        )
        .prop_map(|b| b.into_iter().map(char::from).collect()),
    ]
}

proptest! {
    #![proptest_config(config(cases(256)))]

    /// Proves the parser and validation never panic on a mutated shipped scenario, that every
    /// refusal names a field or a position in the file, and that whatever is accepted builds
    /// and flies with a finite state.
    #[test]
    fn mutated_scenarios_are_refused_with_a_field_or_a_position_or_fly(text in mutated()) {
        match Scenario::from_toml_str(&text) {
            Err(e) => prop_assert!(
                names_a_field_or_a_position(&e),
                "the refusal names neither a field nor a position: {e}\n--- file:\n{text}"
            ),
            Ok(s) => fly_a_little(&s)?,
        }
    }

    /// Proves random text (printable or not) never panics the parser and is refused with a
    /// position.
    #[test]
    fn random_text_is_refused_with_a_position(text in random_text()) {
        if let Err(e) = Scenario::from_toml_str(&text) {
            prop_assert!(names_a_field_or_a_position(&e), "{e}\n--- file:\n{text:?}");
        }
    }
}

/// A file's bytes: a mutated scenario, with (sometimes) random bytes (not UTF-8) inserted.
fn refused_file() -> impl Strategy<Value = Vec<u8>> {
    (
        mutated(),
        proptest::option::of((any::<usize>(), proptest::collection::vec(any::<u8>(), 1..6))),
    )
        .prop_map(|(text, bytes)| {
            let mut b = text.into_bytes();
            if let Some((at, raw)) = bytes {
                let at = at % (b.len() + 1);
                b.splice(at..at, raw);
            }
            b
        })
        .prop_filter("the parser refuses it", |b| {
            std::str::from_utf8(b).map_or(true, |t| Scenario::from_toml_str(t).is_err())
        })
}

proptest! {
    #![proptest_config(config((cases(12 * 20) / 20).max(1)))]

    /// Proves `octo sim` and `octo run` refuse a file the parser refuses with exit 2, an error
    /// naming a field or a position, and write nothing.
    #[test]
    fn octo_refuses_a_bad_file_with_exit_2_and_writes_nothing(bytes in refused_file(), multi in any::<bool>()) {
        let dir = scratch("fuzz-e2e");
        let file = dir.join("bad.toml");
        std::fs::write(&file, &bytes).unwrap();
        let out_dir = dir.join("out");
        let command = if multi { "run" } else { "sim" };
        let out = octo(&[command, "-s", file.to_str().unwrap(), "--out", out_dir.to_str().unwrap()]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        prop_assert_eq!(out.status.code(), Some(2), "octo {}: {}", command, stderr);
        prop_assert!(
            stderr.contains("field `") || (stderr.contains("line ") && stderr.contains("column ")),
            "octo {command}: the error names neither a field nor a position: {stderr}"
        );
        prop_assert!(!out_dir.exists(), "octo {command} wrote {}", out_dir.display());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
