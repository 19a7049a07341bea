//! [`CliError`]: why a subcommand failed, as the exit code it maps to and the error chain it
//! prints.

use std::error::Error;
use std::fmt;

use crate::{EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_INTERRUPTED};

/// Any error, as a source of a [`CliError`].
pub type BoxError = Box<dyn Error + Send + Sync + 'static>;

/// Why a subcommand failed. Each variant is one documented exit code; `message` says what the
/// command was doing (it may be empty when the source says it all) and `source` keeps the
/// cause, printed once by [`CliError::report`].
#[derive(Debug)]
pub enum CliError {
    /// Bad input (a malformed scenario, a bad argument, no such run): nothing was started.
    /// Exit code [`EXIT_BAD_INPUT`].
    BadInput {
        message: String,
        source: Option<BoxError>,
    },
    /// A failure while running. Exit code [`EXIT_FAILURE`].
    Failure {
        message: String,
        source: Option<BoxError>,
    },
    /// Stopped by SIGINT/SIGTERM after a clean shutdown. Exit code [`EXIT_INTERRUPTED`].
    Interrupted {
        message: String,
        source: Option<BoxError>,
    },
}

impl CliError {
    /// Bad input, said by `message` alone.
    pub fn bad_input(message: impl Into<String>) -> Self {
        Self::BadInput {
            message: message.into(),
            source: None,
        }
    }

    /// A failure, said by `message` alone.
    pub fn failure(message: impl Into<String>) -> Self {
        Self::Failure {
            message: message.into(),
            source: None,
        }
    }

    /// An interrupted run, said by its cause.
    pub fn interrupted(source: impl Into<BoxError>) -> Self {
        Self::Interrupted {
            message: String::new(),
            source: Some(source.into()),
        }
    }

    /// The process exit code.
    pub fn exit_code(&self) -> i32 {
        match self {
            Self::BadInput { .. } => EXIT_BAD_INPUT,
            Self::Failure { .. } => EXIT_FAILURE,
            Self::Interrupted { .. } => EXIT_INTERRUPTED,
        }
    }

    fn parts(&self) -> (&str, Option<&BoxError>) {
        match self {
            Self::BadInput { message, source }
            | Self::Failure { message, source }
            | Self::Interrupted { message, source } => (message, source.as_ref()),
        }
    }

    /// The message and every cause, joined by `: `, each said once: a cause whose text its
    /// parent already shows (an error that prints its source) is not repeated.
    pub fn report(&self) -> String {
        let mut text = String::new();
        let mut next: Option<&(dyn Error + 'static)> = Some(self);
        while let Some(err) = next {
            let part = err.to_string();
            if !part.is_empty() && !text.contains(&part) {
                if !text.is_empty() {
                    text.push_str(": ");
                }
                text.push_str(&part);
            }
            next = err.source();
        }
        text
    }
}

impl fmt::Display for CliError {
    /// The message; when it is empty, the source's.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.parts() {
            ("", Some(source)) => source.fmt(f),
            (message, _) => f.write_str(message),
        }
    }
}

impl Error for CliError {
    fn source(&self) -> Option<&(dyn Error + 'static)> {
        self.parts().1.map(|s| &**s as &(dyn Error + 'static))
    }
}

/// Turns any error into a [`CliError`] of the chosen kind, with what the command was doing.
pub trait OrCli<T> {
    /// On error: bad input (exit 2); `message` (may be empty) then the error.
    fn or_bad_input(self, message: impl Into<String>) -> Result<T, CliError>;
    /// On error: a failure (exit 1); `message` (may be empty) then the error.
    fn or_failure(self, message: impl Into<String>) -> Result<T, CliError>;
}

impl<T, E: Into<BoxError>> OrCli<T> for Result<T, E> {
    fn or_bad_input(self, message: impl Into<String>) -> Result<T, CliError> {
        self.map_err(|e| CliError::BadInput {
            message: message.into(),
            source: Some(e.into()),
        })
    }

    fn or_failure(self, message: impl Into<String>) -> Result<T, CliError> {
        self.map_err(|e| CliError::Failure {
            message: message.into(),
            source: Some(e.into()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, thiserror::Error)]
    #[error("cannot read x.toml: {source}")]
    struct ShowsItsSource {
        source: std::io::Error,
    }

    fn io() -> std::io::Error {
        std::io::Error::new(std::io::ErrorKind::NotFound, "no such file")
    }

    #[test]
    fn the_chain_is_printed_once_and_each_kind_has_its_exit_code() {
        let e: Result<(), _> = Err(ShowsItsSource { source: io() });
        let e = e.or_bad_input("").unwrap_err();
        assert_eq!(e.report(), "cannot read x.toml: no such file");
        assert_eq!(e.exit_code(), EXIT_BAD_INPUT);
        let e = Err::<(), _>(io()).or_failure("cannot write y").unwrap_err();
        assert_eq!(e.report(), "cannot write y: no such file");
        assert_eq!(e.exit_code(), EXIT_FAILURE);
        let e = CliError::interrupted("interrupted: stopped the run at frame 3");
        assert_eq!(e.report(), "interrupted: stopped the run at frame 3");
        assert_eq!(e.exit_code(), EXIT_INTERRUPTED);
        assert_eq!(
            CliError::bad_input("--x must be 1").report(),
            "--x must be 1"
        );
    }

    #[test]
    fn an_anyhow_context_keeps_its_causes() {
        let e = anyhow::Error::new(io()).context("cannot copy the figure");
        let e = Err::<(), _>(e).or_failure("").unwrap_err();
        assert_eq!(e.report(), "cannot copy the figure: no such file");
    }
}
