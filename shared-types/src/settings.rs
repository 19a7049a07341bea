//! Stage settings a scenario may set: its `[controller]` and `[fdd]` tables, each an overlay
//! of that stage's shipped settings (the controller's gains, the FDD's detector settings): the
//! keys given replace the shipped values, nested tables key by key, the rest stay. Every place
//! that builds a stage resolves them through [`overlay`] — the in-process simulator, the stage
//! processes of a multi-process run, replay — so a scenario flies the same settings everywhere.

use serde::Serialize;
use serde::de::DeserializeOwned;

/// The settings a scenario sets over the shipped ones, as given (what the summary records).
#[derive(Debug, Clone, Default, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageSettings {
    /// Keys of the controller's gains.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<toml::Table>,
    /// Keys of the FDD's detector settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fdd: Option<toml::Table>,
}

impl StageSettings {
    /// What `scenario` sets; None when it sets neither table.
    pub fn of(scenario: &crate::scenario::Scenario) -> Option<Self> {
        (scenario.controller.is_some() || scenario.fdd.is_some()).then(|| Self {
            controller: scenario.controller.clone(),
            fdd: scenario.fdd.clone(),
        })
    }
}

/// Why a settings table does not apply to its stage.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[{section}]: {detail}")]
pub struct SettingsError {
    /// The scenario's section (`controller`, `fdd`).
    pub section: &'static str,
    /// What is wrong, naming the key (an unknown key lists the valid ones).
    pub detail: String,
}

/// `defaults` with the keys of `table` replacing theirs ([`merge`]); `defaults` itself, bit
/// for bit, without a table. A key the settings do not have, a value of the wrong type or a
/// number that is not finite is refused, naming the key.
pub fn overlay<T: Serialize + DeserializeOwned + Clone>(
    section: &'static str,
    defaults: &T,
    table: Option<&toml::Table>,
) -> Result<T, SettingsError> {
    let Some(table) = table else {
        return Ok(defaults.clone());
    };
    let error = |detail: String| SettingsError { section, detail };
    if let Some(key) = non_finite(table, "") {
        return Err(error(format!("`{key}` must be a finite number")));
    }
    let base = match toml::Value::try_from(defaults) {
        Ok(toml::Value::Table(t)) => t,
        Ok(_) => return Err(error("the stage's settings are not a table".to_string())),
        Err(e) => return Err(error(e.to_string())),
    };
    let apply = |over: &toml::Table| -> Result<T, toml::de::Error> {
        let mut merged = base.clone();
        merge(&mut merged, over);
        toml::Value::Table(merged).try_into()
    };
    apply(table).map_err(|e| {
        // The message of a value's deserializer names no key: find the key that fails alone.
        let key = leaves(table, "")
            .into_iter()
            .find(|(_, one)| apply(one).is_err())
            .map(|(path, _)| path);
        match key {
            Some(key) => error(format!("`{key}`: {}", e.message())),
            None => error(e.message().to_string()),
        }
    })
}

/// Every leaf of `table` (a value that is not a table) as its dotted path and a table that
/// holds only it.
fn leaves(table: &toml::Table, prefix: &str) -> Vec<(String, toml::Table)> {
    table
        .iter()
        .flat_map(|(k, v)| {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            let wrap = |inner: toml::Value| {
                let mut t = toml::Table::new();
                t.insert(k.clone(), inner);
                t
            };
            match v {
                toml::Value::Table(sub) => leaves(sub, &path)
                    .into_iter()
                    .map(|(p, one)| (p, wrap(toml::Value::Table(one))))
                    .collect::<Vec<_>>(),
                _ => vec![(path, wrap(v.clone()))],
            }
        })
        .collect()
}

/// Overlays `over` onto `base`, key by key (nested tables merged; anything else replaced).
pub fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// The first key (dotted path) of `table` holding a non-finite float.
fn non_finite(table: &toml::Table, prefix: &str) -> Option<String> {
    fn check(v: &toml::Value, path: String) -> Option<String> {
        match v {
            toml::Value::Float(f) if !f.is_finite() => Some(path),
            toml::Value::Table(t) => non_finite(t, &path),
            toml::Value::Array(a) => a
                .iter()
                .enumerate()
                .find_map(|(i, x)| check(x, format!("{path}[{i}]"))),
            _ => None,
        }
    }
    table.iter().find_map(|(k, v)| {
        let path = if prefix.is_empty() {
            k.clone()
        } else {
            format!("{prefix}.{k}")
        };
        check(v, path)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Inner {
        a: f64,
        b: [f64; 2],
    }

    #[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Settings {
        gain: f64,
        inner: Inner,
        band: f64,
    }

    fn defaults() -> Settings {
        Settings {
            gain: 1.5,
            inner: Inner {
                a: 2.0,
                b: [3.0, 4.0],
            },
            band: f64::INFINITY,
        }
    }

    /// Proves the overlay: no table gives the defaults, the keys given replace theirs (nested
    /// key by key, arrays whole), and a bad key, type or number is refused naming it.
    #[test]
    fn keys_given_replace_the_defaults_and_bad_ones_are_named() {
        let d = defaults();
        assert_eq!(overlay("s", &d, None).unwrap(), d);
        let t: toml::Table = toml::from_str("gain = 2.5\n[inner]\nb = [5.0, 6.0]\n").unwrap();
        let got = overlay("s", &d, Some(&t)).unwrap();
        assert_eq!(
            got,
            Settings {
                gain: 2.5,
                inner: Inner {
                    a: 2.0,
                    b: [5.0, 6.0]
                },
                band: f64::INFINITY,
            }
        );
        for (text, needle) in [
            ("gian = 2.0", "gian"),
            ("gain = \"high\"", "`gain`"),
            ("[inner]\nb = [1.0]", "`inner.b`"),
            ("[inner]\na = nan", "inner.a"),
        ] {
            let t: toml::Table = toml::from_str(text).unwrap();
            let err = overlay("s", &d, Some(&t)).unwrap_err();
            assert!(
                err.to_string().starts_with("[s]: ") && err.to_string().contains(needle),
                "{text}: {err}"
            );
        }
    }
}
