//! The library's one error type: bad input, or a run or output that failed.
//!
//! The command line maps these to exit codes in one place (`cli::exit_code`): 2 for
//! [`Error::Input`], 1 for [`Error::Run`].

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input (a scenario, sweep or log file, or an argument); the message names the file, the
    /// key and what was expected. Nothing was written.
    #[error("{0}")]
    Input(String),
    /// A run, or writing its outputs, failed.
    #[error(transparent)]
    Run(#[from] anyhow::Error),
    /// A signal stopped the work; every log was finalised. The process exits 128 + `signal`.
    #[error("stopped by signal {signal}; {what}")]
    Interrupted {
        /// The signal's number (2 SIGINT, 15 SIGTERM, 1 SIGHUP).
        signal: i32,
        /// What was kept ("the log was finalised", …).
        what: String,
    },
    /// Standard output was closed by its reader (`armlab … | head`): stop quietly.
    #[error("standard output closed")]
    BrokenPipe,
}

impl Error {
    /// A bad-input error with this message.
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }

    /// The message, for bad input; `None` for a run failure.
    pub fn input_message(&self) -> Option<&str> {
        match self {
            Error::Input(m) => Some(m),
            _ => None,
        }
    }
}

/// A result with the library's error.
pub type Result<T, E = Error> = std::result::Result<T, E>;
