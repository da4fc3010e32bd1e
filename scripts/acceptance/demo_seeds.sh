#!/usr/bin/env bash
# Acceptance for issue 3: the demo's accuracy on the default seed and seeds 1-5, the
# laser-offset scenario's along-track bias, and same-seed determinism. Prints a table.
# Usage: scripts/acceptance/demo_seeds.sh [OUT_DIR]   (not part of CI: ~2-3 min)
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/demo}"
cargo build --release -q -p sextant-cli
bin=target/release/sextant
row() { python3 - "$1" "$2" <<'PY'
import json, sys
m = json.load(open(sys.argv[2] + "/metrics.json"))
print(f"| {sys.argv[1]:<22} | {m['ate_rmse_m']:.4f} | {m['heading_rmse_rad']:.4f} | {m['max_position_error_m']:.3f} | {m['along_track_mean_m']:+.4f} | {m['cross_track_mean_m']:+.4f} | {m['converged_after_s']} | {m['mean_update_ms']:.2f} | {m['p99_update_ms']:.2f} |")
PY
}
echo "| run | ate_rmse_m | heading_rmse_rad | max_pos_m | along_mean_m | cross_mean_m | converged_after_s | mean_ms | p99_ms |"
echo "|---|---|---|---|---|---|---|---|---|"
for seed in 0 1 2 3 4 5; do
  "$bin" demo --seed "$seed" --out "$out/seed$seed" > "$out.seed$seed.log" 2>&1 || { echo "seed $seed failed"; cat "$out.seed$seed.log"; exit 1; }
  row "seed $seed" "$out/seed$seed"
done
for seed in 0 1 2; do
  "$bin" demo --seed "$seed" --scenario laser-offset --out "$out/offset$seed" > "$out.offset$seed.log" 2>&1
  row "laser-offset seed $seed" "$out/offset$seed"
done
"$bin" demo --seed 0 --out "$out/seed0-again" > /dev/null 2>&1
python3 - "$out/seed0" "$out/seed0-again" <<'PY'
import json, sys
a, b = (json.load(open(d + "/metrics.json")) for d in sys.argv[1:])
timing = {"mean_update_ms", "p99_update_ms"}
diff = [k for k in a if k not in timing and a[k] != b[k]]
print("same seed, two runs: " + ("identical metrics (timings aside)" if not diff else f"DIFFERENT in {diff}"))
PY
