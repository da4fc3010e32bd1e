//! `sextant map_info` (not implemented yet).

/// Arguments.
#[derive(clap::Args)]
pub struct MapInfoArgs {}

/// Runs the command.
pub fn run(_args: MapInfoArgs) -> anyhow::Result<()> {
    anyhow::bail!("not implemented yet")
}
