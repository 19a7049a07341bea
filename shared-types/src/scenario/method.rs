//! The control method a scenario is flown with.

use serde::{Deserialize, Serialize};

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

    /// The method called `name` ([`Method::name`]), if any.
    pub fn from_name(name: &str) -> Option<Method> {
        Self::ALL.into_iter().find(|m| m.name() == name)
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
