#!/usr/bin/env bash
# Acceptance aid for issues 5 and 6 (not part of CI): how the default settings carry over
# to sequences we do not have. Simulates each race track of ../shared/data/maps along its
# raceline (centre line where there is none) with `sextant simulate`, then runs
# `sextant localize` (default settings, --init-file from the sequence) against the
# sequence's truth, and prints one markdown row per run with issue 5's bars for the
# simulated bags (APE RMSE <= 0.05 m, heading RMSE <= 1 deg, max error <= 0.25 m) and the
# sensor-reset counters.
#
#   scripts/acceptance/sim_tracks.sh [OUT_DIR]
#
# Environment: TRACKS (default: every racetrack_* folder), SEEDS (default "1 2 3"),
# SCENARIO (default obstacles: unmapped boxes), SPEED (default 8 m/s), DURATION (default
# 60 s), CONFIG (a Sextant YAML for localize; default none), SEXTANT_BIN (default: a
# release build). A track whose path `simulate` rejects (a raceline point in a wall)
# gets a row saying so.
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/sim_tracks}"
seeds="${SEEDS:-1 2 3}"
scenario="${SCENARIO:-obstacles}"
speed="${SPEED:-8}"
duration="${DURATION:-60}"
maps=../shared/data/maps
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="${SEXTANT_BIN:-target/release/sextant}"
cfg=(); [ -n "${CONFIG:-}" ] && cfg=(--config "$CONFIG")
if [ -n "${TRACKS:-}" ]; then
  read -r -a tracks <<< "$TRACKS"
else
  tracks=()
  for d in "$maps"/racetrack_*; do tracks+=("${d##*/racetrack_}"); done
fi
mkdir -p "$out"
echo "| track | path | seed | APE RMSE m | heading RMSE deg | max m | bars | sensor resets | searches |"
echo "|---|---|---|---|---|---|---|---|---|"
for t in "${tracks[@]}"; do
  d="$maps/racetrack_$t"
  kind=raceline; [ -f "$d/${t}_raceline.csv" ] || kind=centerline
  for seed in $seeds; do
    o="$out/${t}_${kind}_$seed"
    if ! "$bin" simulate --map "$d/${t}_map.yaml" --path "$d/${t}_${kind}.csv" --speed "$speed" \
        --duration "$duration" --scenario "$scenario" --seed "$seed" --out "$o/sim" > "$o.sim.log" 2>&1; then
      echo "| $t | $kind | $seed | simulate failed: $(tail -1 "$o.sim.log") | | | | | |"
      continue
    fi
    "$bin" localize --map "$d/${t}_map.yaml" --bag "$o/sim/bag" --init-file "$o/sim/initial_pose.json" \
      --truth "$o/sim/truth.tum" --seed 0 "${cfg[@]}" --out "$o/loc" > "$o.loc.log" 2>&1 \
      || { echo "| $t | $kind | $seed | localize failed: $(tail -1 "$o.loc.log") | | | | | |"; continue; }
    python3 - "$o/loc" "$t" "$kind" "$seed" <<'PY'
import json, os, sys
d, t, kind, seed = sys.argv[1:5]
m = json.load(open(os.path.join(d, "metrics.json")))
c = json.load(open(os.path.join(d, "run.json")))["localizer"]
deg = m["heading_rmse_rad"] * 57.29578
ok = m["ate_rmse_m"] <= 0.05 and deg <= 1.0 and m["max_position_error_m"] <= 0.25
print(f"| {t} | {kind} | {seed} | {m['ate_rmse_m']:.4f} | {deg:.3f} | {m['max_position_error_m']:.3f} | "
      f"{'met' if ok else 'NOT met'} | {c['sensor_resets']} | {c['reset_searches']} |")
PY
  done
done
