//! The uncertain world end to end: realistic flights are reproducible per seed and differ
//! between seeds, every shipped campaign scenario loads and flies, and what the stages are
//! handed holds nothing of the world, the faults or the seed.

use octo::sim::{simulate, simulate_flight};
use octo_runtime::spec::StageBrief;
use octo_tests::workspace_root;
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Profile, Scenario};

fn campaign_scenario(name: &str) -> Scenario {
    Scenario::load(&workspace_root().join(format!("launch/campaigns/{name}.toml"))).unwrap()
}

/// Proves a realistic flight is deterministic per seed (same digest twice) and that the seed
/// decides the world (another seed, another world and trajectory).
#[test]
fn a_realistic_flight_is_deterministic_per_seed() {
    let s = campaign_scenario("random-fault")
        .with_duration_s(25.0)
        .unwrap();
    assert_eq!(s.world.profile, Profile::Realistic);
    let fly = |seed| {
        let f = Flight::draw(&s, seed);
        let r = simulate_flight(&f, Method::Sta).unwrap().summary;
        (f.world_digest(), r.trajectory_digest, r.world.digest)
    };
    let (w1, t1, reported) = fly(11);
    assert_eq!(w1, reported, "the summary names the world it flew");
    assert_eq!(fly(11), (w1.clone(), t1.clone(), reported));
    let (w2, t2, _) = fly(12);
    assert_ne!(w1, w2);
    assert_ne!(t1, t2);
}

/// Proves the realistic world changes the flight: the same scenario in the ideal world
/// tracks the reference far more closely (measured with `octo sim`, sta, 20 s: ideal max error
/// 0.07 mm, realistic 52 mm; asserted: realistic > 5× ideal), so the world reaches the plant.
#[test]
fn the_realistic_world_reaches_the_plant() {
    let realistic = campaign_scenario("realistic-fault-free")
        .with_duration_s(20.0)
        .unwrap();
    let mut ideal = realistic.clone();
    ideal.world = Default::default();
    let r = simulate(&realistic, Method::Sta).unwrap().summary;
    let i = simulate(&ideal, Method::Sta).unwrap().summary;
    assert!(!r.crashed && !i.crashed);
    assert!(
        r.tracking.max_error_m > 5.0 * i.tracking.max_error_m,
        "realistic {} m vs ideal {} m",
        r.tracking.max_error_m,
        i.tracking.max_error_m
    );
    assert_eq!(i.world.profile, "ideal");
    assert_eq!(r.world.profile, "realistic");
}

/// Proves what a stage is handed (the run spec's brief) holds no trace of the world, the
/// fault schedule or the seed, for a realistic scenario with drawn faults: only the nominal
/// vehicle, the reference and the run's settings.
#[test]
fn the_stages_are_handed_the_nominal_model_only() {
    let s = campaign_scenario("random-fault");
    let brief = serde_json::to_value(StageBrief::of(&s)).unwrap();
    let keys: Vec<&str> = brief
        .as_object()
        .unwrap()
        .keys()
        .map(String::as_str)
        .collect();
    for forbidden in ["world", "faults", "seed", "sensors"] {
        assert!(!keys.contains(&forbidden), "{forbidden} in {keys:?}");
    }
    let text = brief.to_string();
    assert!(
        !text.contains("realistic") && !text.contains("prop-loss"),
        "{text}"
    );
    assert_eq!(brief["vehicle"], serde_json::to_value(s.vehicle).unwrap());
}

/// Proves every shipped campaign scenario loads, is realistic (or, named `ideal-*`, the ideal
/// counterpart the comparison sets beside it), and that a campaign's flight seeds give every
/// realistic flight its own world while the draw ignores the method.
#[test]
fn the_shipped_campaign_scenarios_load_and_draw_their_own_worlds() {
    let dir = workspace_root().join("launch/campaigns");
    let mut names = Vec::new();
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::load(&path).unwrap();
            let ideal = s.name.starts_with("ideal-");
            let expected = if ideal {
                Profile::Ideal
            } else {
                Profile::Realistic
            };
            assert_eq!(s.world.profile, expected, "{}", path.display());
            let a = Flight::draw(&s, flight_seed(1, &s.name, 0));
            let b = Flight::draw(&s, flight_seed(1, &s.name, 1));
            if !ideal {
                assert_ne!(a.world_digest(), b.world_digest());
            }
            let mut other = s.clone();
            other.method = Method::Hybrid;
            assert_eq!(
                Flight::draw(&other, flight_seed(1, &s.name, 0)).world_digest(),
                a.world_digest()
            );
            names.push(s.name);
        }
    }
    names.sort();
    assert_eq!(
        names,
        [
            "calibration-single-loss",
            "ideal-fault-free",
            "ideal-motor-noise",
            "ideal-partial-loss",
            "ideal-random-fault",
            "ideal-total-loss",
            "random-fault",
            "random-partial-loss",
            "random-total-loss",
            "realistic-fault-free",
            "realistic-motor-noise",
            "realistic-partial-loss",
            "realistic-total-loss"
        ]
    );
}
