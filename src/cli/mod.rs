//! Subcommands of the `quadswarm` binary that have grown past a few lines.

pub mod sweep;
