//! Subcommands of the `quadswarm` binary that have grown past a few lines.

pub mod bench;
pub mod dense;
pub mod generate;
pub mod sweep;
