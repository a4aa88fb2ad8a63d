//! One module per subcommand.

pub mod args;
pub mod check_rig;
pub mod compare;
pub mod demo;
pub mod eval;
pub mod figure;
pub mod merge;
pub mod panda;
pub mod rig;
pub mod robustness;
pub mod scenarios;
pub mod simulate;
pub mod sweep;
