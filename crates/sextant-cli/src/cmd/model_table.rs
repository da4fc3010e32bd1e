//! `sextant model_table` (not implemented yet).

/// Arguments.
#[derive(clap::Args)]
pub struct ModelTableArgs {}

/// Runs the command.
pub fn run(_args: ModelTableArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
