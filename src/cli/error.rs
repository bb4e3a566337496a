//! The command line's one error type and its exit codes: 2 for bad input (the message names
//! the field and the value), 1 for a run or a file that failed, 130 / 143 / 129 for a run
//! stopped by SIGINT / SIGTERM / SIGHUP (its summary and recordings are still written).

use std::process::ExitCode;

/// Why a subcommand did not succeed.
#[derive(Debug)]
pub enum CliError {
    /// Bad input: a scenario, a flag's value, a file that is not what it should be (exit 2).
    BadInput(String),
    /// A run or an output that failed (exit 1); the message, if any, is printed.
    Failed(Option<String>),
    /// The run was stopped by a signal (exit 130, 143 or 129).
    Interrupted,
}

impl CliError {
    /// Bad input with a message.
    pub fn bad(msg: impl std::fmt::Display) -> Self {
        Self::BadInput(msg.to_string())
    }

    /// A failure with a message.
    pub fn failed(msg: impl std::fmt::Display) -> Self {
        Self::Failed(Some(msg.to_string()))
    }

    /// Prints the message (if any) on stderr and gives the exit code.
    pub fn report(self) -> ExitCode {
        match self {
            Self::BadInput(m) => {
                eprintln!("error: {m}");
                ExitCode::from(2)
            }
            Self::Failed(m) => {
                if let Some(m) = m {
                    eprintln!("error: {m}");
                }
                ExitCode::from(1)
            }
            Self::Interrupted => ExitCode::from(
                quadswarm::signals::received().map_or(130, quadswarm::signals::exit_code),
            ),
        }
    }
}

/// The exit code of a subcommand's result.
pub fn exit(r: Result<(), CliError>) -> ExitCode {
    r.map_or_else(CliError::report, |()| ExitCode::SUCCESS)
}

/// Bad input, reported now: the message names the field and the value (exit 2).
pub fn bad_input(msg: impl std::fmt::Display) -> ExitCode {
    CliError::bad(msg).report()
}
