#!/usr/bin/env bash
# Acceptance for issue 6: global localization, kidnap recovery and slip on the shared maps.
# Usage: scripts/acceptance/robust.sh [RUNS] [OUT_DIR]   (not part of CI: long)
# Every experiment runs the defaults (sensor resetting on); KIDNAP_CONFIG=FILE gives the
# kidnap runs a config, SLIP_CONFIG=FILE the slip runs (e.g. configs/beams241.yaml).
set -euo pipefail
cd "$(dirname "$0")/../.."
runs="${1:-50}"
out="${2:-target/acceptance/robust}"
mkdir -p "$out"
cargo build --release -q -p sextant-cli
bin=target/release/sextant
maps=(../shared/data/maps/f1tenth_levine/levine.yaml
      ../shared/data/maps/mit_stata_basement/basement_fixed.map.yaml
      ../shared/data/maps/racetrack_Spielberg/Spielberg_map.yaml
      ../shared/data/maps/racetrack_Monza/Monza_map.yaml
      ../shared/data/maps/racetrack_Silverstone/Silverstone_map.yaml)
kidnap_config="${KIDNAP_CONFIG:-}"
slip_args=(); [ -n "${SLIP_CONFIG:-}" ] && slip_args=(--config "$SLIP_CONFIG")
for kind in global kidnap; do
  for map in "${maps[@]}"; do
    name=$(basename "$(dirname "$map")")
    args=()
    [ "$kind" = kidnap ] && [ -n "$kidnap_config" ] && args=(--config "$kidnap_config")
    "$bin" experiment "$kind" --map "$map" --runs "$runs" "${args[@]}" \
      --json "$out/$kind-$name.json" | tail -1
  done
done
for map in "${maps[2]}" "${maps[0]}"; do
  name=$(basename "$(dirname "$map")")
  "$bin" experiment slip --map "$map" --runs 4 "${slip_args[@]}" --json "$out/slip-$name.json" | tail -1
done
