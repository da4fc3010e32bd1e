#!/usr/bin/env bash
# Acceptance for issue 5 (not part of CI): `sextant localize` throughput on the 90 s,
# 40 Hz, 1080-beam Spielberg bag: median wall time over REPS runs (default 5) per config,
# interleaved, as x real time; plus the reading/writing overhead alone (10 particles).
#   scripts/acceptance/throughput.sh [OUT_DIR] [CONFIG.yaml ...]   (no config = defaults)
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/throughput}"; shift || true
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="${SEXTANT_BIN:-target/release/sextant}"
reps="${REPS:-5}"
s=../shared/data/sim/spielberg_centerline_nominal
map=../shared/data/maps/racetrack_Spielberg/Spielberg_map.yaml
mkdir -p "$out"
printf 'filter:\n  particles: 10\nkld:\n  enabled: false\nrecovery:\n  enabled: false\nglobal:\n  reinit_after_lost_s: null\n  reset:\n    enabled: false\n' > "$out/io_only.yaml"
configs=("default" "$out/io_only.yaml" "$@")
for ((r = 0; r < reps; r++)); do
  for c in "${configs[@]}"; do
    name=$(basename "$c" .yaml)
    args=(); [ "$c" != default ] && args=(--config "$c")
    "$bin" localize --map "$map" --bag "$s/bag" --init-file "$s/initial_pose.json" "${args[@]}" \
      --out "$out/$name" > /dev/null 2>&1
    python3 -c "import json;r=json.load(open('$out/$name/run.json'));print('$name', r['wall_s'], r['real_time_factor'])" >> "$out/times.txt"
  done
done
python3 - "$out/times.txt" <<'PY'
import collections, statistics, sys
t = collections.defaultdict(list)
for line in open(sys.argv[1]):
    n, w, f = line.split()
    t[n].append(float(w))
print(f"machine: {open('/proc/cpuinfo').read().split('model name')[1].split(':')[1].splitlines()[0].strip()}, "
      f"{len(open('/proc/cpuinfo').read().split('processor')) - 1} CPUs, load average {open('/proc/loadavg').read().split()[0]}")
print("| config | runs | median wall s | x real time (90 s) |")
print("|---|---|---|---|")
for n, ws in t.items():
    m = statistics.median(ws)
    print(f"| {n} | {len(ws)} | {m:.2f} | {90.0 / m:.1f} |")
PY
