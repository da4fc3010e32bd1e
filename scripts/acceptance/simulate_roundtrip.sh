#!/usr/bin/env bash
# Acceptance for issue 5 (not part of CI): `sextant localize` on a bag written by
# `sextant simulate` reproduces the in-memory demo's accuracy. Same track (seed), same
# laps, same filter settings and seed; the bag path goes through map_server PNG, the
# centre-line CSV and the rosbag2 MCAP bag (f32 scans) instead of memory.
#   scripts/acceptance/simulate_roundtrip.sh [OUT_DIR] [SEEDS...]
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/roundtrip}"; shift || true
seeds=("${@:-0 1 2}"); seeds=(${seeds[@]})
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="${SEXTANT_BIN:-target/release/sextant}"
mkdir -p "$out"
row() { python3 - "$1" "$2" <<'PY'
import json, sys
m = json.load(open(sys.argv[2] + "/metrics.json"))
print(f"| {sys.argv[1]} | {m['scans']} | {m['ate_rmse_m']:.4f} | {m['heading_rmse_rad']:.4f} | {m['max_position_error_m']:.3f} | {m['along_track_mean_m']:+.4f} | {m['cross_track_mean_m']:+.4f} | {m['converged_after_s']} |")
PY
}
echo "| run | scans | APE RMSE m | heading RMSE rad | max m | along mean m | cross mean m | converged after s |"
echo "|---|---|---|---|---|---|---|---|"
for seed in "${seeds[@]}"; do
  "$bin" demo --seed "$seed" --out "$out/demo$seed" > "$out/demo$seed.log" 2>&1
  row "demo, seed $seed (in memory)" "$out/demo$seed"
  "$bin" map generate --kind track --seed "$seed" --out "$out/maps$seed" > /dev/null
  "$bin" simulate --map "$out/maps$seed/track.yaml" --path "$out/maps$seed/track_centerline.csv" \
    --laps 3 --seed "$seed" --preset racing --out "$out/sim$seed" > "$out/sim$seed.log"
  "$bin" localize --map "$out/maps$seed/track.yaml" --bag "$out/sim$seed/bag" \
    --init-file "$out/sim$seed/initial_pose.json" --truth "$out/sim$seed/truth.tum" --seed "$seed" \
    --out "$out/loc$seed" > "$out/loc$seed.log" 2>&1
  row "simulate + localize, seed $seed (bag)" "$out/loc$seed"
done
