#!/usr/bin/env bash
# Acceptance for issue 5 (not part of CI): `sextant localize` on the shared recordings,
# beside the nav2 AMCL core peer (tuned preset) scored by evo. Prints markdown tables.
#
#   scripts/acceptance/recordings.sh [sim|carmen|all] [OUT_DIR]
#
# Environment: CONFIG_SIM / CONFIG_CARMEN = a Sextant YAML config for the sim bags / the
# CARMEN logs (default: none, the library defaults); PEERS=0 skips the amcl peer;
# SEED (default 0); VENVS (default target/venvs) holds the peers' venvs.
# sim: the two f1tenth bags with --init-file from the sequence, scored against truth.tum.
# carmen: the six logs initialised at the first reference pose on the reference map,
# scored against reference.tum by index (n-th estimate with n-th reference pose).
set -euo pipefail
cd "$(dirname "$0")/../.."
what="${1:-all}"
out="${2:-target/acceptance/recordings}"
venvs="${VENVS:-$PWD/target/venvs}"
seed="${SEED:-0}"
mkdir -p "$out"
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="${SEXTANT_BIN:-target/release/sextant}"
data=../shared/data
peers=../shared/peers

metrics_row() { # name dir [amcl_json]
python3 - "$@" <<'PY'
import json, sys, os
name, d = sys.argv[1], sys.argv[2]
m = json.load(open(os.path.join(d, "metrics.json")))
r = json.load(open(os.path.join(d, "run.json")))
peer = "-"
if len(sys.argv) > 3 and os.path.exists(sys.argv[3]):
    p = json.load(open(sys.argv[3]))
    t = p["translation_m"]
    peer = f"{t.get('rmse', float('nan')):.3f} / {t.get('max', float('nan')):.2f}"
conv = m["converged_after_s"]
div = "no" if conv is not None and m["max_position_error_m"] <= 1.0 else ("DIVERGED" if conv is not None else "never converged")
print(f"| {name} | {m['scans']} | {m['ate_rmse_m']:.4f} | {m['heading_rmse_rad']*57.29578:.3f} | {m['max_position_error_m']:.3f} | "
      f"{m['along_track_mean_m']:+.4f} | {m['cross_track_mean_m']:+.4f} | {div} | {m['mean_update_ms']:.2f} | {r['real_time_factor']:.1f} | {peer} |")
PY
}
header() {
  echo "| input | scans | APE RMSE m | heading RMSE deg | max m | along mean m | cross mean m | divergence | update ms | x real time | amcl tuned RMSE / max m |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
}

if [ "$what" = sim ] || [ "$what" = all ]; then
  header
  for seq in spielberg_centerline_nominal levine_corridor_loop; do
    s="$data/sim/$seq"
    map="$s/$(python3 -c "import json;print(json.load(open('$s/meta.json'))['map_yaml'])")"
    cfg=(); [ -n "${CONFIG_SIM:-}" ] && cfg=(--config "$CONFIG_SIM")
    "$bin" localize --map "$map" --bag "$s/bag" --init-file "$s/initial_pose.json" --truth "$s/truth.tum" \
      --seed "$seed" "${cfg[@]}" --out "$out/$seq" > "$out/$seq.log" 2>&1 || { cat "$out/$seq.log"; exit 1; }
    peer_json=""
    if [ "${PEERS:-1}" = 1 ]; then
      python3 "$peers/amcl/run_amcl.py" --venv "$venvs/amcl" bag "$s/bag" "$map" --initial-from "$s/initial_pose.json" \
        --out "$out/$seq.amcl.tum" --preset tuned > "$out/$seq.amcl.log" 2>&1
      python3 "$peers/evo/ape.py" --venv "$venvs/evo" "$s/truth.tum" "$out/$seq.amcl.tum" --json "$out/$seq.amcl.ape.json" > /dev/null
      peer_json="$out/$seq.amcl.ape.json"
    fi
    metrics_row "$seq" "$out/$seq" $peer_json
  done
  echo
fi

if [ "$what" = carmen ] || [ "$what" = all ]; then
  header
  for name in intel aces csail freiburg-079 infinite-corridor freiburg-campus; do
    d="$data/logs/carmen_$name"
    init=$(python3 - "$d/reference.tum" <<'PY'
import math, sys
for line in open(sys.argv[1]):
    if line.startswith("#") or not line.strip():
        continue
    t, x, y, z, qx, qy, qz, qw = map(float, line.split())
    print(f"{x},{y},{2*math.atan2(qz, qw)}")
    break
PY
)
    cfg=(); [ -n "${CONFIG_CARMEN:-}" ] && cfg=(--config "$CONFIG_CARMEN")
    "$bin" localize --map "$d/map/$name.yaml" --bag "$d/original/$name-corrected.log.gz" --init "$init" \
      --seed "$seed" "${cfg[@]}" --out "$out/carmen_$name" > "$out/carmen_$name.log" 2>&1 || { cat "$out/carmen_$name.log"; exit 1; }
    # The log's own reference, paired by index, as a check of the by-stamp pairing above.
    "$bin" eval --truth "$d/reference.tum" --estimate "$out/carmen_$name/estimate.tum" --by-index \
      --json "$out/carmen_$name/by_index.json" > /dev/null
    peer_json=""
    if [ "${PEERS:-1}" = 1 ]; then
      python3 "$peers/amcl/run_amcl.py" --venv "$venvs/amcl" carmen "$d/original/$name-corrected.log.gz" "$d/map/$name.yaml" \
        --initial-from "$d/reference.tum" --out "$out/carmen_$name.amcl.tum" --preset tuned > "$out/carmen_$name.amcl.log" 2>&1
      python3 "$peers/evo/ape.py" --venv "$venvs/evo" "$d/reference.tum" "$out/carmen_$name.amcl.tum" --json "$out/carmen_$name.amcl.ape.json" > /dev/null
      peer_json="$out/carmen_$name.amcl.ape.json"
    fi
    metrics_row "$name" "$out/carmen_$name" $peer_json
  done
fi
