//! `octo compare --campaign` end to end: two small real campaigns (the same short total-loss
//! scenario in the ideal and the realistic profile) compared side by side; the statistics
//! recomputed from their flights.csv; the generated blocks replaced between their markers;
//! bad campaign folders refused.

use std::path::{Path, PathBuf};

use octo::campaign::rows::{FLIGHT_COLUMNS, FlightRow, read_csv_file};
use octo_tests::{octo, scratch};
use serde_json::Value;

/// Two total losses in 12 s of the helix, in the world `profile`.
fn scenario(profile: &str) -> String {
    format!(
        r#"
name = "{profile}-total-loss"
duration_s = 12.0
[trajectory]
kind = "helix"
[[faults]]
t_s = 4.0
motor = 1
loss = 1.0
[[faults]]
t_s = 8.0
motor = 5
loss = 1.0
[world]
profile = "{profile}"
"#
    )
}

const METHODS: [&str; 3] = ["sta", "aftc-online", "hybrid"];
const FLIGHTS: u64 = 3;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn ok(args: &[&str]) -> std::process::Output {
    let o = octo(args);
    assert!(
        o.status.success(),
        "octo {args:?} failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    o
}

/// Flies the scenario of `profile` into `dir/<profile>` and returns the folder.
fn campaign(dir: &Path, profile: &str) -> PathBuf {
    let file = dir.join(format!("{profile}.toml"));
    std::fs::write(&file, scenario(profile)).unwrap();
    let out = dir.join(profile);
    let mut args = vec!["campaign", "--scenario", s(&file), "--method"];
    args.extend(METHODS);
    let flights = FLIGHTS.to_string();
    args.extend([
        "--flights",
        &flights,
        "--seed",
        "5",
        "--jobs",
        "1",
        "--quiet",
        "--out",
        s(&out),
    ]);
    ok(&args);
    out
}

fn f(v: &Value) -> f64 {
    match v.as_str() {
        Some("inf") => f64::INFINITY,
        _ => v.as_f64().unwrap_or_else(|| panic!("not a number: {v}")),
    }
}

/// The median of `v` (type 7: the middle value, or the mean of the two middle ones).
fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The campaign comparison reproduces, cell by cell, what the rows of flights.csv say
/// (distinct worlds counted once, survival, the crash-inclusive median worst deviation,
/// worlds paired against the reference), scores the methods, flags ties symmetrically, and
/// writes its tables between the markers of the results and README files, leaving the rest
/// untouched.
#[test]
fn campaigns_are_compared_side_by_side_from_their_rows() {
    let dir = scratch("compare-campaign");
    let realistic = campaign(&dir, "realistic");
    let ideal = campaign(&dir, "ideal");
    let results = dir.join("results.md");
    let readme = dir.join("README.md");
    let marked = |begin: &str, end: &str| format!("before\n{begin}\nold\n{end}\nafter\n");
    std::fs::write(
        &results,
        marked(
            "<!-- octo compare: begin (generated, do not edit) -->",
            "<!-- octo compare: end -->",
        ),
    )
    .unwrap();
    std::fs::write(
        &readme,
        marked(
            "<!-- octo compare headline: begin (generated, do not edit) -->",
            "<!-- octo compare headline: end -->",
        ),
    )
    .unwrap();
    let out = dir.join("compare");
    let printed = ok(&[
        "compare",
        "--campaign",
        s(&realistic),
        s(&ideal),
        "--reference",
        "sta",
        "--out",
        s(&out),
        "--results",
        s(&results),
        "--readme",
        s(&readme),
    ]);
    let json: Value =
        serde_json::from_slice(&std::fs::read(out.join("comparison.json")).unwrap()).unwrap();
    assert_eq!(json["profiles"], serde_json::json!(["ideal", "realistic"]));
    assert_eq!(json["scenarios"], serde_json::json!(["total-loss"]));
    assert_eq!(json["reference"], "sta");

    let mut rows: Vec<FlightRow> = Vec::new();
    for d in [&realistic, &ideal] {
        rows.extend(read_csv_file::<FlightRow>(&d.join("flights.csv"), &FLIGHT_COLUMNS).unwrap());
    }
    // The distinct worlds of each profile, as the rows say (a method's flights with equal
    // trajectories are one): the realistic campaign draws a world per flight; the ideal one,
    // with fixed faults and no noise, flies one world three times (its world digests differ:
    // draws the ideal world never uses).
    let mut distinct_per_profile: std::collections::BTreeMap<&str, usize> = Default::default();
    let cells = json["cells"].as_array().unwrap();
    assert_eq!(cells.len(), 2 * METHODS.len());
    for cell in cells {
        let (profile, method) = (cell["profile"].as_str().unwrap(), cell["method"].as_str());
        let mine: Vec<&FlightRow> = rows
            .iter()
            .filter(|r| r.profile == profile && Some(r.method.name()) == method)
            .collect();
        assert_eq!(mine.len() as u64, FLIGHTS, "{cell}");
        assert_eq!(cell["flights_flown"], FLIGHTS);
        let mut seen = std::collections::BTreeSet::new();
        let distinct: Vec<&FlightRow> = mine
            .iter()
            .copied()
            .filter(|r| seen.insert(r.trajectory_digest.clone()))
            .collect();
        distinct_per_profile.insert(profile, distinct.len());
        assert_eq!(cell["flights"], distinct.len() as u64, "{cell}");
        let survivors = distinct.iter().filter(|r| !r.crashed).count();
        assert_eq!(cell["survival"]["successes"], survivors as u64, "{cell}");
        // Crash-inclusive: a crashed flight is the worst deviation, +∞.
        let devs: Vec<f64> = distinct
            .iter()
            .filter(|r| r.worst_fault_deviation_m.is_some() || r.crashed)
            .map(|r| {
                if r.crashed {
                    f64::INFINITY
                } else {
                    r.worst_fault_deviation_m.unwrap()
                }
            })
            .collect();
        if devs.is_empty() {
            assert!(cell["worst_fault_deviation_m"].is_null(), "{cell}");
        } else {
            let want = median(devs.clone());
            let got = f(&cell["worst_fault_deviation_m"]["median"]);
            assert!(
                got == want || (got - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{got} vs {want}"
            );
            assert_eq!(cell["worst_fault_deviation_m"]["n"], devs.len() as u64);
            // One distinct world is one flight: no interval.
            assert_eq!(
                cell["worst_fault_deviation_m"]["ci95"].is_null(),
                distinct.len() == 1,
                "{cell}"
            );
        }
    }
    assert_eq!(distinct_per_profile["realistic"], FLIGHTS as usize);
    assert_eq!(distinct_per_profile["ideal"], 1);
    // Every method but the reference paired with it on the same distinct worlds, per profile.
    let paired = json["paired"].as_array().unwrap();
    assert_eq!(paired.len(), 2 * (METHODS.len() - 1));
    for p in paired {
        assert_ne!(p["method"], "sta");
        let worlds = if p["profile"] == "ideal" { 1 } else { FLIGHTS };
        assert_eq!(
            (p["worlds"].as_u64(), p["unpaired_worlds"].as_u64()),
            (Some(worlds), Some(0)),
            "{p}"
        );
    }

    // Table III: per profile, on the deviation, the lowest mean scores 3, the highest 1; ties
    // are symmetric and only between methods scored differently.
    let scores = json["scores"].as_array().unwrap();
    for profile in ["ideal", "realistic"] {
        let mine: Vec<&Value> = scores.iter().filter(|x| x["profile"] == profile).collect();
        assert_eq!(mine.len(), METHODS.len());
        let dev = |x: &Value| -> Value {
            x["criteria"]
                .as_array()
                .unwrap()
                .iter()
                .find(|c| c["criterion"] == "deviation")
                .unwrap()
                .clone()
        };
        let valued: Vec<(f64, u64)> = mine
            .iter()
            .map(|x| dev(x))
            .filter(|d| !d["value"].is_null())
            .map(|d| (f(&d["value"]["value"]), d["points"].as_u64().unwrap()))
            .collect();
        if let (Some(lo), Some(hi)) = (
            valued.iter().min_by(|a, b| a.0.total_cmp(&b.0)),
            valued.iter().max_by(|a, b| a.0.total_cmp(&b.0)),
        ) {
            assert_eq!(lo.1, 3, "{profile}: {valued:?}");
            if hi.0 > lo.0 {
                assert_eq!(hi.1, 1, "{profile}: {valued:?}");
            }
        }
        for x in &mine {
            for c in x["criteria"].as_array().unwrap() {
                for other in c["ties_with"].as_array().unwrap() {
                    let y = mine.iter().find(|y| y["method"] == *other).unwrap();
                    let back = y["criteria"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .find(|d| d["criterion"] == c["criterion"])
                        .unwrap();
                    assert_ne!(back["points"], c["points"]);
                    assert!(
                        back["ties_with"].as_array().unwrap().contains(&x["method"]),
                        "ties are symmetric: {x} / {y}"
                    );
                }
            }
        }
    }

    // The blocks, between their markers; what surrounds them kept.
    let text = std::fs::read_to_string(&results).unwrap();
    assert!(
        text.starts_with("before\n") && text.ends_with("after\n"),
        "{text}"
    );
    assert!(!text.contains("\nold\n"), "{text}");
    assert!(
        text.contains("### Table III from the campaigns: total-loss"),
        "{text}"
    );
    assert!(text.contains("| survival (more) | ideal |"), "{text}");
    assert!(text.contains("| survival (more) | realistic |"), "{text}");
    // The ideal campaign's one world flown three times is reported as one, without interval.
    assert!(
        text.contains("| total-loss | hybrid | ideal | 1 world (3 flown) | 100.0 % (1 world) |"),
        "{text}"
    );
    assert!(
        text.contains("| total-loss | aftc-online | realistic | 3 |"),
        "{text}"
    );
    assert!(text.contains("method − sta"), "{text}");
    assert!(
        text.contains("Measured with `octo compare --campaign"),
        "{text}"
    );
    let head = std::fs::read_to_string(&readme).unwrap();
    assert!(
        head.starts_with("before\n") && head.ends_with("after\n"),
        "{head}"
    );
    assert!(
        head.contains("### Table III from the campaigns: total-loss"),
        "{head}"
    );
    assert!(!head.contains("### Paired differences"), "{head}");
    let stdout = String::from_utf8(printed.stdout).unwrap();
    assert!(
        stdout.contains("| total-loss | sta | realistic | 3 |"),
        "{stdout}"
    );
    let md = std::fs::read_to_string(out.join("comparison.md")).unwrap();
    assert!(text.contains(&md), "the results block holds comparison.md");
}

/// A folder that is not a campaign, the same scenario from two folders and `--duration-s`
/// with `--campaign` are bad input (exit code 2), and no comparison is written.
#[test]
fn bad_campaign_folders_are_refused() {
    let dir = scratch("compare-campaign-bad");
    let empty = dir.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = dir.join("out");
    let o = octo(&["compare", "--campaign", s(&empty), "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(String::from_utf8_lossy(&o.stderr).contains("not a campaign folder"));
    assert!(!out.exists());

    let ideal = campaign(&dir, "ideal");
    let o = octo(&[
        "compare",
        "--campaign",
        s(&ideal),
        s(&ideal),
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("is in two campaign folders"),
        "{o:?}"
    );
    assert!(!out.exists());

    let o = octo(&[
        "compare",
        "--campaign",
        s(&ideal),
        "--duration-s",
        "5",
        "--out",
        s(&out),
    ]);
    assert_eq!(o.status.code(), Some(2), "{o:?}");
    assert!(!out.exists());
}
