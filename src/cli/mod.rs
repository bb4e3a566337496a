//! The subcommands of the `quadswarm` binary, one module each, with the value parsers they
//! share (`args`) and the error type that maps to exit codes (`error`).

pub mod args;
pub mod bench;
pub mod dense;
pub mod error;
pub mod generate;
pub mod plot;
pub mod run;
pub mod sweep;
pub mod validate;
