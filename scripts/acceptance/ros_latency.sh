#!/usr/bin/env bash
# Acceptance for issue 7 (not part of CI): `sextant ros` against the Cyclone DDS peer of
# scripts/ros/harness.py on the Spielberg bag at real-time pace, at 2000 and 10000
# particles (each compared with `sextant localize` on the same config and seed), printing
# the node's scan-to-pose latency p50 / p99, drops and the largest pose difference.
#
#   scripts/acceptance/ros_latency.sh [OUT_DIR] [SECONDS]
#
# SECONDS (default 90, the whole bag) limits the stretch played. Runs as root: every DDS
# process runs inside a network namespace with only loopback up, deleted on exit.
# Environment: SEXTANT_BIN (default: a release build), SEXTANT_PYTHON (default: the
# oracle venv of scripts/test.sh), PARTICLES (default "2000 10000"), SEED (default 7).
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/ros}"
secs="${2:-90}"
seed="${SEED:-7}"
target="${CARGO_TARGET_DIR:-$PWD/target}"
py="${SEXTANT_PYTHON:-${SEXTANT_VENV:-$target/venvs/oracles}/bin/python}"
[ -x "$py" ] || { echo "no python with cyclonedds at $py: run scripts/test.sh once" >&2; exit 1; }
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="${SEXTANT_BIN:-$target/release/sextant}"
seq=../shared/data/sim/spielberg_centerline_nominal
map=../shared/data/maps/racetrack_Spielberg/Spielberg_map.yaml
mkdir -p "$out"
ns="sextant-accept-$$"
cleanup() { ip netns delete "$ns" 2>/dev/null || true; }
trap cleanup EXIT
ip netns add "$ns"
ip -n "$ns" link set lo up
ip -n "$ns" link set lo multicast on
ip -n "$ns" route add 224.0.0.0/4 dev lo

echo "| particles | scans | dropped | latency p50 ms | latency p99 ms | update p50 ms | max pose diff vs localize m |"
echo "|---|---|---|---|---|---|---|"
for n in ${PARTICLES:-2000 10000}; do
    d="$out/p$n"
    mkdir -p "$d"
    printf 'filter:\n  particles: %s\nkld:\n  enabled: false\n' "$n" > "$d/config.yaml"
    "$bin" localize --map "$map" --bag "$seq/bag" --config "$d/config.yaml" \
        --init-file "$seq/initial_pose.json" --seed "$seed" --out "$d/localize" > "$d/localize.log"
    timeout $((secs + 120)) ip netns exec "$ns" "$py" scripts/ros/harness.py run --sextant "$bin" \
        --bag "$seq/bag" --map "$map" --init-file "$seq/initial_pose.json" \
        --expected "$d/localize/estimate.tum" --config "$d/config.yaml" --particles "$n" \
        --seed "$seed" --domain 78 --end "$secs" --latency-only --out "$d" > "$d/harness.log" 2>&1 || true
    "$py" - "$d/harness.json" "$n" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
l, u = r.get("latency_ms", {}), r.get("update_ms", {})
f = lambda v, p=2: "n/a" if v is None else f"{v:.{p}f}"
print(f"| {sys.argv[2]} | {l.get('n')} | {r.get('dropped_scans')} | {f(l.get('p50'))} | {f(l.get('p99'))} "
      f"| {f(u.get('p50'))} | {f(r.get('max_pose_diff_m'), 6) if r.get('max_pose_diff_m') is not None else 'n/a'} |"
      + ("" if not r.get("failures") else f" failed: {', '.join(r['failures'])}"))
PY
done
