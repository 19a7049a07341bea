//! The architecture's promises, checked: the algorithm crates build without any transport or
//! runtime crate, and every shipped scenario flies exactly as it did before the re-cut.

use std::path::Path;
use std::process::Command;

use shared_types::scenario::{Method, Scenario};

/// Crates the algorithm libraries must never pull in (transport, runtime, process shell).
const RUNTIME_CRATES: [&str; 6] = [
    "iceoryx2",
    "tracing-subscriber",
    "hdrhistogram",
    "signal-hook",
    "octo-runtime",
    "octo-supervisor",
];

/// The algorithm crates; none may depend on another stage's crate.
const ALGORITHM_CRATES: [&str; 5] = [
    "octo-model",
    "octo-plant",
    "octo-controller",
    "octo-fdd",
    "octo-allocator",
];

fn workspace_root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the workspace")
}

/// The normal (non-dev, non-build) dependencies of `package`, by name.
fn normal_dependencies(package: &str) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".to_string());
    let out = Command::new(cargo)
        .current_dir(workspace_root())
        .args(["tree", "-e", "normal", "--prefix", "none", "-p", package])
        .output()
        .expect("cargo tree can be started");
    assert!(
        out.status.success(),
        "cargo tree -p {package} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut names: Vec<String> = text
        .lines()
        .skip(1) // the package itself
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect();
    names.sort();
    names.dedup();
    names
}

/// Proves item 1 of the crate graph: `cargo tree -e normal -p` each algorithm crate lists
/// neither iceoryx2 nor any runtime crate, nor another stage's crate. Fails as soon as one of
/// them gains such a dependency (e.g. shared-types' `zero-copy` feature turned on by default).
#[test]
fn the_algorithm_crates_depend_on_no_transport_no_runtime_and_no_other_stage() {
    for package in ALGORITHM_CRATES {
        let deps = normal_dependencies(package);
        assert!(
            deps.iter().any(|d| d == "nalgebra" || d == "serde"),
            "{package}: cargo tree listed nothing plausible: {deps:?}"
        );
        for forbidden in RUNTIME_CRATES {
            assert!(
                !deps.iter().any(|d| d == forbidden),
                "{package} depends on {forbidden}: {deps:?}"
            );
        }
        for other in ALGORITHM_CRATES {
            if other != package && other != "octo-model" {
                assert!(
                    !deps.iter().any(|d| d == other),
                    "{package} depends on the stage crate {other}"
                );
            }
        }
    }
}

/// Proves the re-cut changed no behaviour: every shipped scenario × method, flown in-process,
/// has the digest recorded before it (`tests/golden/digests.txt`; the lockstep tests tie the
/// multi-process runs to the in-process ones). Any change to the model, a controller, the FDD,
/// an allocator or the frame order changes a digest.
#[test]
fn every_shipped_scenario_flies_bit_for_bit_as_recorded() {
    let golden = std::fs::read_to_string(workspace_root().join("tests/golden/digests.txt"))
        .expect("tests/golden/digests.txt");
    let mut checked = 0;
    for line in golden
        .lines()
        .filter(|l| !l.starts_with('#') && !l.is_empty())
    {
        let fields: Vec<&str> = line.split_whitespace().collect();
        let [scenario_name, method_name, digest] = fields[..] else {
            panic!("malformed line {line:?}");
        };
        let method = Method::ALL
            .into_iter()
            .find(|m| m.name() == method_name)
            .unwrap_or_else(|| panic!("unknown method {method_name}"));
        let path = workspace_root().join(format!("launch/scenarios/{scenario_name}.toml"));
        let mut scenario = Scenario::load(&path).unwrap();
        scenario.method = method;
        let result = octo::sim::simulate(&scenario, method).unwrap();
        assert_eq!(
            result.summary.trajectory_digest, digest,
            "{scenario_name} flown by {method_name} changed"
        );
        checked += 1;
    }
    assert_eq!(checked, 20, "four scenarios × five methods");
}
