#!/usr/bin/env bash
# Acceptance for issue 4 (not part of CI): Sextant's ray casters beside RangeLibc's on the
# MIT basement (the peer's `pf` configuration: 1300² cells at 0.0504 m, 10 m max range,
# 112 angle bins, 4000 particles × 61 beams over 270°), one thread, in the same run:
# ROUNDS rounds, each running our bench and then the peer's, and the median of the rounds.
# Then two-thread scaling of our backends and `sextant bench filter`.
#
#   scripts/acceptance/raycast_vs_rangelibc.sh [OUT_DIR]
#
# Environment: ROUNDS (default 3); VENVS (default target/venvs) holds the peer's venv;
# NATIVE=1 builds Sextant with `-C target-cpu=native`, as the peer's pip build compiles
# RangeLibc with `-march=native` (default 1; the binary goes to target/native).
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/raycast}"
rounds="${ROUNDS:-3}"
venvs="${VENVS:-$PWD/target/venvs}"
mkdir -p "$out" "$venvs"
map=../shared/data/maps/mit_stata_basement/basement_fixed.map.yaml
if [ "${NATIVE:-1}" = 1 ]; then
  RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="$PWD/target/native" cargo build --release -q -p sextant-cli
  bin=target/native/release/sextant
else
  cargo build --release -q -p sextant-cli
  bin="${CARGO_TARGET_DIR:-target}/release/sextant"
fi
for r in $(seq 1 "$rounds"); do
  echo "round $r: sextant" >&2
  "$bin" bench raycast --map "$map" --threads 1 --reps 5 --json "$out/sextant.$r.json" > "$out/sextant.$r.md"
  echo "round $r: rangelibc" >&2
  python3 ../shared/peers/rangelibc/bench_rangelibc.py --venv "$venvs/rangelibc" --configs pf \
    --json-out "$out/rangelibc.$r.json" > "$out/rangelibc.$r.md"
done
echo "two-thread scaling" >&2
"$bin" bench raycast --map "$map" --threads 1,2 --reps 11 --json "$out/threads.json" > "$out/threads.md"
for spec in "4000 1" "100000 2"; do
  set -- $spec
  "$bin" bench filter --map "$map" --particles "$1" --beams 61 --backend lut --threads "$2" \
    --json "$out/filter.lut.$1.$2.json" > /dev/null
  "$bin" bench filter --map "$map" --particles "$1" --beams 61 --backend facet --threads "$2" \
    --json "$out/filter.facet.$1.$2.json" > /dev/null
done
python3 - "$out" "$rounds" <<'PY'
import json, statistics, sys, glob, os
out, rounds = sys.argv[1], int(sys.argv[2])
med = statistics.median
ours = [json.load(open(f"{out}/sextant.{r}.json")) for r in range(1, rounds + 1)]
peer = [json.load(open(f"{out}/rangelibc.{r}.json")) for r in range(1, rounds + 1)]
pairs = {"bresenham": "bl", "ray_marching": "rm", "cddt": "cddt", "pcddt": "pcddt", "lut": "glt"}
def ours_of(name, key):
    return med([next(x[key] for x in run if x["backend"] == name) for run in ours])
def peer_of(method, key):
    return med([next(x[key] for x in run if x["method"] == method) for run in peer])
print(f"Median of {rounds} interleaved rounds, one thread, filter pattern (tight cloud 4000 x 61).")
print("Our rates are medians of our repetitions (../CONTRACT.md); the peer's script reports the")
print("best of its 5 batch calls, so 'best / best' sets our fastest repetition beside it.")
print("| ours | rays/s | global rays/s | build s | heap MiB | err p95 / p99 px | peer | rays/s | global rays/s | construct s | RSS MiB | err p95 px | ratio tight | ratio global | best / best tight | best / best global |")
print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
names = [x["backend"] for x in ours[0]]
for n in names:
    o = ours_of(n, "rays_per_s_filter"); og = ours_of(n, "rays_per_s_filter_global")
    row = f"| {n} | {o/1e6:.1f}M | {og/1e6:.1f}M | {ours_of(n,'build_s'):.2f} | {ours_of(n,'heap_bytes')/2**20:.1f} | {ours_of(n,'err_p95_px'):.2f} / {ours_of(n,'err_p99_px'):.2f} |"
    if n in pairs:
        m = pairs[n]
        p = peer_of(m, "pf_tracking_many_rays_per_s"); pg = peer_of(m, "pf_global_many_rays_per_s")
        ob = ours_of(n, "rays_per_s_filter_best"); ogb = ours_of(n, "rays_per_s_filter_global_best")
        row += f" {m} | {p/1e6:.1f}M | {pg/1e6:.1f}M | {peer_of(m,'construct_s'):.2f} | {peer_of(m,'rss_delta_MiB'):.0f} | {peer_of(m,'acc_p95_abs_px'):.2f} | {o/p:.2f} | {og/pg:.2f} | {ob/p:.2f} | {ogb/pg:.2f} |"
    else:
        row += " - | | | | | | | | | |"
    print(row)
t = json.load(open(f"{out}/threads.json"))
print("\nTwo threads / one thread, filter pattern (11 repetitions, the two thread counts")
print("taking turns of 10 ms within each sample; rates are medians, 'paired' is the median")
print("of the 11 per-repetition ratios, 'of medians' the ratio of the two medians):")
print("| backend | 1 thread | 2 threads | paired tight | of medians | paired global |")
print("|---|---|---|---|---|---|")
for n in names:
    one = next(x for x in t if x["backend"] == n and x["threads"] == 1)
    two = next(x for x in t if x["backend"] == n and x["threads"] == 2)
    o, w = one["rays_per_s_filter"], two["rays_per_s_filter"]
    print(f"| {n} | {o/1e6:.1f}M | {w/1e6:.1f}M | {two['filter_speedup']:.2f} | {w/o:.2f} "
          f"| {two['filter_global_speedup']:.2f} |")
print("\n`sextant bench filter` (motion + casting + beam table + resampling):")
print("| backend | particles | beams | threads | steps/s |")
print("|---|---|---|---|---|")
for f in sorted(glob.glob(f"{out}/filter.*.json")):
    j = json.load(open(f))
    print(f"| {j['backend']} | {j['particles']} | {j['beams']} | {j['threads']} | {j['steps_per_s']:.1f} |")
PY
