//! What a campaign flies: the scenarios (loaded, cut to the duration override, with their
//! files' digests), the methods, the flight count, the seed and the shard ([`CampaignSpec`]),
//! validated before anything is written; the [`CampaignIdentity`] that shards of one campaign
//! share; and the canonical flight list ([`CampaignSpec::plan`]).

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::{Deserialize, Serialize};
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};

/// Most flights per scenario a campaign accepts.
pub const MAX_FLIGHTS: u64 = 100_000_000;

/// One shard of a campaign: `index` of `count` (1-based). Shard K of N flies the flights of
/// index k with k mod N = K − 1 (every method of a world stays in the same shard).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: u64,
    pub count: u64,
}

impl Shard {
    /// The whole campaign (shard 1 of 1).
    pub const WHOLE: Shard = Shard { index: 1, count: 1 };

    /// True when flight `k` belongs to this shard.
    pub fn holds(&self, k: u64) -> bool {
        k % self.count == self.index - 1
    }

    /// True for shard 1 of 1.
    pub fn is_whole(&self) -> bool {
        *self == Self::WHOLE
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl FromStr for Shard {
    type Err = String;

    /// `K/N` with 1 ≤ K ≤ N.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("expected K/N with 1 <= K <= N (e.g. 2/4), got {s:?}");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let index: u64 = k.trim().parse().map_err(|_| bad())?;
        let count: u64 = n.trim().parse().map_err(|_| bad())?;
        if index == 0 || count == 0 || index > count {
            return Err(bad());
        }
        Ok(Self { index, count })
    }
}

/// A scenario of the campaign: the file as given, its digest, the scenario as flown (the
/// duration override applied).
#[derive(Debug, Clone)]
pub struct ScenarioSource {
    pub path: PathBuf,
    /// BLAKE3 of the file's bytes (hex).
    pub file_blake3: String,
    pub scenario: Scenario,
}

impl ScenarioSource {
    /// Loads and validates `path`, then applies `duration_s`.
    pub fn load(path: &Path, duration_s: Option<f64>) -> Result<Self, SpecError> {
        let bytes = std::fs::read(path)
            .map_err(|e| SpecError(format!("cannot read scenario file {}: {e}", path.display())))?;
        let text = String::from_utf8(bytes.clone())
            .map_err(|_| SpecError(format!("{} is not UTF-8 text", path.display())))?;
        let mut scenario = Scenario::from_toml_str(&text).map_err(|e| {
            SpecError(format!(
                "in {}: {}",
                path.display(),
                e.to_string().trim_end()
            ))
        })?;
        if let Some(d) = duration_s {
            scenario = scenario
                .with_duration_s(d)
                .map_err(|e| SpecError(format!("--duration-s {d} for {}: {e}", path.display())))?;
        }
        crate::sim::SimConfig::of(&scenario)
            .map_err(|e| SpecError(format!("in {}: {e}", path.display())))?;
        Ok(Self {
            path: path.to_path_buf(),
            file_blake3: blake3::hash(&bytes).to_hex().to_string(),
            scenario,
        })
    }
}

/// Bad input: why a campaign cannot be flown (nothing was started or written).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct SpecError(pub String);

/// A campaign to fly.
#[derive(Debug, Clone)]
pub struct CampaignSpec {
    /// In campaign order; names unique.
    pub scenarios: Vec<ScenarioSource>,
    /// In campaign order; no repeats.
    pub methods: Vec<Method>,
    /// Flights per scenario (each flown by every method), all shards together.
    pub flights: u64,
    pub seed: u64,
    /// `--duration-s`, applied to every scenario.
    pub duration_s: Option<f64>,
    pub shard: Shard,
    /// Worker threads (results do not depend on it).
    pub jobs: usize,
    /// Write each flight's time series under this folder as
    /// `<scenario>-<method>-<k>/timeseries.csv`.
    pub timeseries_dir: Option<PathBuf>,
    /// Also write each flight's `flight.mcap` beside its time series.
    pub flight_logs: bool,
}

impl CampaignSpec {
    /// Loads the scenarios and checks everything: at least one scenario and one method, no
    /// method twice, no two scenarios with the same name, 1..=[`MAX_FLIGHTS`] flights, at
    /// least one worker.
    pub fn new(
        scenario_files: &[PathBuf],
        methods: &[Method],
        flights: u64,
        seed: u64,
        duration_s: Option<f64>,
        shard: Shard,
        jobs: usize,
    ) -> Result<Self, SpecError> {
        if scenario_files.is_empty() {
            return Err(SpecError("no scenario (give --scenario FILE)".into()));
        }
        if methods.is_empty() {
            return Err(SpecError("no method (give --method M)".into()));
        }
        for (i, m) in methods.iter().enumerate() {
            if methods[..i].contains(m) {
                return Err(SpecError(format!("method {m} is given twice")));
            }
        }
        if !(1..=MAX_FLIGHTS).contains(&flights) {
            return Err(SpecError(format!(
                "--flights must be within 1..={MAX_FLIGHTS}, got {flights}"
            )));
        }
        if jobs == 0 {
            return Err(SpecError("--jobs must be at least 1".into()));
        }
        if shard.index == 0 || shard.index > shard.count {
            return Err(SpecError(format!("bad shard {shard}: needs 1 <= K <= N")));
        }
        let mut scenarios: Vec<ScenarioSource> = Vec::new();
        for path in scenario_files {
            let s = ScenarioSource::load(path, duration_s)?;
            if let Some(other) = scenarios
                .iter()
                .find(|o| o.scenario.name == s.scenario.name)
            {
                return Err(SpecError(format!(
                    "two scenarios are named {:?}: {} and {} (a campaign tells its scenarios \
                     apart by name)",
                    s.scenario.name,
                    other.path.display(),
                    path.display()
                )));
            }
            scenarios.push(s);
        }
        Ok(Self {
            scenarios,
            methods: methods.to_vec(),
            flights,
            seed,
            duration_s,
            shard,
            jobs,
            timeseries_dir: None,
            flight_logs: false,
        })
    }

    /// What every shard of this campaign shares.
    pub fn identity(&self) -> CampaignIdentity {
        CampaignIdentity {
            scenarios: self
                .scenarios
                .iter()
                .map(|s| ScenarioId {
                    name: s.scenario.name.clone(),
                    file: s.path.display().to_string(),
                    file_blake3: s.file_blake3.clone(),
                    profile: s.scenario.world.profile.name().to_string(),
                    duration_s: s.scenario.duration_s,
                })
                .collect(),
            methods: self.methods.clone(),
            flights: self.flights,
            seed: self.seed,
            duration_override_s: self.duration_s,
            octo_version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// The flights of this shard in canonical order: scenario (campaign order), flight index
    /// k, method (campaign order).
    pub fn plan(&self) -> Vec<PlannedFlight> {
        let mut out = Vec::new();
        for (si, s) in self.scenarios.iter().enumerate() {
            for k in (0..self.flights).filter(|k| self.shard.holds(*k)) {
                for &method in &self.methods {
                    out.push(PlannedFlight {
                        scenario_index: si,
                        k,
                        method,
                        seed: flight_seed(self.seed, &s.scenario.name, k),
                    });
                }
            }
        }
        out
    }

    /// The flight `p` of the plan: its scenario flown by its method, drawn from its seed.
    pub fn flight(&self, p: &PlannedFlight) -> Flight {
        let mut s = self.scenarios[p.scenario_index].scenario.clone();
        s.method = p.method;
        Flight::draw(&s, p.seed)
    }
}

/// One flight of the plan.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlannedFlight {
    pub scenario_index: usize,
    /// Flight index within the scenario.
    pub k: u64,
    pub method: Method,
    /// `flight_seed(campaign seed, scenario name, k)`.
    pub seed: u64,
}

/// One scenario as the campaign recorded it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioId {
    pub name: String,
    /// The file as given on the command line (informative: not compared by the merge).
    pub file: String,
    /// BLAKE3 of the file's bytes.
    pub file_blake3: String,
    /// World profile.
    pub profile: String,
    /// Duration flown (after the override), s.
    pub duration_s: f64,
}

/// What identifies a campaign: two shards merge only when these are equal (file paths aside).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CampaignIdentity {
    pub scenarios: Vec<ScenarioId>,
    pub methods: Vec<Method>,
    /// Flights per scenario, all shards together.
    pub flights: u64,
    pub seed: u64,
    /// `--duration-s`, if given.
    pub duration_override_s: Option<f64>,
    /// The octo version that flew it.
    pub octo_version: String,
}

impl CampaignIdentity {
    /// Scenario names, in campaign order.
    pub fn scenario_names(&self) -> Vec<String> {
        self.scenarios.iter().map(|s| s.name.clone()).collect()
    }

    /// The first way `self` and `other` are different campaigns, said in words; `None` when
    /// they are the same campaign.
    pub fn difference(&self, other: &Self) -> Option<String> {
        let names = |c: &Self| c.scenario_names().join(", ");
        if self.scenario_names() != other.scenario_names() {
            return Some(format!("scenarios [{}] vs [{}]", names(self), names(other)));
        }
        for (a, b) in self.scenarios.iter().zip(&other.scenarios) {
            if a.file_blake3 != b.file_blake3 {
                return Some(format!(
                    "scenario {} comes from different files ({} blake3 {}… vs {} blake3 {}…)",
                    a.name,
                    a.file,
                    &a.file_blake3[..a.file_blake3.len().min(12)],
                    b.file,
                    &b.file_blake3[..b.file_blake3.len().min(12)]
                ));
            }
            if a.duration_s != b.duration_s || a.profile != b.profile {
                return Some(format!("scenario {} is flown differently", a.name));
            }
        }
        let methods = |c: &Self| {
            c.methods
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(" ")
        };
        if self.methods != other.methods {
            return Some(format!(
                "methods [{}] vs [{}]",
                methods(self),
                methods(other)
            ));
        }
        if self.flights != other.flights {
            return Some(format!("--flights {} vs {}", self.flights, other.flights));
        }
        if self.seed != other.seed {
            return Some(format!("--seed {} vs {}", self.seed, other.seed));
        }
        if self.duration_override_s != other.duration_override_s {
            let d = |v: Option<f64>| v.map_or_else(|| "none".to_string(), |d| d.to_string());
            return Some(format!(
                "--duration-s {} vs {}",
                d(self.duration_override_s),
                d(other.duration_override_s)
            ));
        }
        if self.octo_version != other.octo_version {
            return Some(format!(
                "octo {} vs {}",
                self.octo_version, other.octo_version
            ));
        }
        None
    }

    /// The command that flies this campaign (shard `shard`) into `out`.
    pub fn command(&self, shard: Shard, out: &Path) -> String {
        let mut words = vec!["octo".to_string(), "campaign".to_string()];
        for s in &self.scenarios {
            words.push("--scenario".into());
            words.push(shell_word(&s.file));
        }
        for m in &self.methods {
            words.push("--method".into());
            words.push(m.name().into());
        }
        words.push("--flights".into());
        words.push(self.flights.to_string());
        words.push("--seed".into());
        words.push(self.seed.to_string());
        if let Some(d) = self.duration_override_s {
            words.push("--duration-s".into());
            words.push(d.to_string());
        }
        if !shard.is_whole() {
            words.push("--shard".into());
            words.push(shard.to_string());
        }
        words.push("--out".into());
        words.push(shell_word(&out.display().to_string()));
        words.join(" ")
    }
}

/// `w` quoted for a POSIX shell when it needs it.
fn shell_word(w: &str) -> String {
    let plain = !w.is_empty()
        && w.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./=:+@%,".contains(c));
    if plain {
        w.to_string()
    } else {
        format!("'{}'", w.replace('\'', "'\\''"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_parse_and_partition_the_flights() {
        assert_eq!("2/4".parse::<Shard>(), Ok(Shard { index: 2, count: 4 }));
        for bad in ["3/2", "0/2", "x", "1/0", "1/", "/2", "-1/2", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        let shards: Vec<Shard> = (1..=3).map(|i| Shard { index: i, count: 3 }).collect();
        for k in 0..20 {
            assert_eq!(shards.iter().filter(|s| s.holds(k)).count(), 1);
        }
        assert!(Shard::WHOLE.holds(17));
    }

    fn identity() -> CampaignIdentity {
        CampaignIdentity {
            scenarios: vec![ScenarioId {
                name: "a".into(),
                file: "x/a.toml".into(),
                file_blake3: "00ff".repeat(16),
                profile: "realistic".into(),
                duration_s: 12.0,
            }],
            methods: vec![Method::Sta, Method::Hybrid],
            flights: 4,
            seed: 1,
            duration_override_s: Some(12.0),
            octo_version: "0.1.0".into(),
        }
    }

    /// Two shards are one campaign when everything but the files' paths agrees; the first
    /// difference is named.
    #[test]
    fn identities_name_their_first_difference() {
        let a = identity();
        let mut b = identity();
        b.scenarios[0].file = "/elsewhere/a.toml".into();
        assert_eq!(a.difference(&b), None);
        b.scenarios[0].file_blake3 = "11ee".repeat(16);
        assert!(a.difference(&b).unwrap().contains("different files"));
        let mut c = identity();
        c.methods.reverse();
        assert!(
            a.difference(&c)
                .unwrap()
                .contains("methods [sta hybrid] vs [hybrid sta]")
        );
        let mut d = identity();
        d.duration_override_s = None;
        assert_eq!(a.difference(&d).unwrap(), "--duration-s 12 vs none");
        assert_eq!(
            a.command(Shard { index: 2, count: 3 }, Path::new("out dir")),
            "octo campaign --scenario x/a.toml --method sta --method hybrid --flights 4 \
             --seed 1 --duration-s 12 --shard 2/3 --out 'out dir'"
        );
    }

    #[test]
    fn shell_words_are_quoted_when_needed() {
        assert_eq!(
            shell_word("launch/campaigns/a.toml"),
            "launch/campaigns/a.toml"
        );
        assert_eq!(shell_word("my file"), "'my file'");
        assert_eq!(shell_word("it's"), "'it'\\''s'");
    }
}
