//! `sextant simulate` (not implemented yet).

/// Arguments.
#[derive(clap::Args)]
pub struct SimulateArgs {}

/// Runs the command.
pub fn run(_args: SimulateArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
