//! The library's one error type: bad input, or a run or output that failed, or a stop request.
//!
//! Errors are classified where they arise: a scenario, sweep or log file, an argument or an
//! output location that cannot be used is [`Error::Input`] (found before any work); a run, a
//! sink or an output that fails during the work is [`Error::Run`]; a stop request (a signal, or a
//! caller's stop flag) is [`Error::Interrupted`]. The command line maps these to exit codes in
//! one place (`cli::exit_code`): 2 for input, 1 for a run, 128 + n after signal n.

/// What went wrong.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input (a scenario, sweep or log file, an argument or an output location); the message
    /// names the file, the key and what was expected. Nothing was written.
    #[error("{0}")]
    Input(String),
    /// A run, or writing its outputs, failed.
    #[error(transparent)]
    Run(#[from] anyhow::Error),
    /// A stop request ended the work; every log was finalised. After a signal the process exits
    /// 128 + `signal`.
    #[error("{}", interrupted_text(*.signal, .what))]
    Interrupted {
        /// The signal's number (2 SIGINT, 15 SIGTERM, 1 SIGHUP), or `None` when the caller's
        /// stop flag was set without a signal.
        signal: Option<i32>,
        /// What was kept ("the log was finalised", …), or what was stopped.
        what: String,
    },
    /// Standard output was closed by its reader (`armlab … | head`): stop quietly.
    #[error("standard output closed")]
    BrokenPipe,
}

fn interrupted_text(signal: Option<i32>, what: &str) -> String {
    match signal {
        Some(n) => format!("stopped by signal {n}; {what}"),
        None => format!("stopped; {what}"),
    }
}

impl Error {
    /// A bad-input error with this message.
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }

    /// A stop request (no signal known here) that ended `what`.
    pub fn interrupted(what: impl Into<String>) -> Self {
        Error::Interrupted {
            signal: None,
            what: what.into(),
        }
    }
}

/// A result with the library's error.
pub type Result<T, E = Error> = std::result::Result<T, E>;
