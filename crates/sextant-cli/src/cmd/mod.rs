//! One module per subcommand: its clap arguments and its `run`.

pub mod bench;
pub mod demo;
pub mod eval;
pub mod experiment;
pub mod localize;
pub mod map_generate;
pub mod map_info;
pub mod model_table;
pub mod ros;
pub mod simulate;
