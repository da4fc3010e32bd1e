//! `sextant map_generate` (not implemented yet).

/// Arguments.
#[derive(clap::Args)]
pub struct MapGenerateArgs {}

/// Runs the command.
pub fn run(_args: MapGenerateArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
