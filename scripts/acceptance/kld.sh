#!/usr/bin/env bash
# Acceptance for issue 6's KLD point (not part of CI): accuracy of KLD-sampling in steady
# tracking against the fixed-count run, on the two simulated bags, over SEEDS seeds.
#
#   scripts/acceptance/kld.sh [OUT_DIR] [FLOOR ...]   (default floors: the config's)
#
# Runs `sextant localize` (default settings, one rayon thread, two runs at a time) with
# KLD off (the fixed count, filter.particles) and with KLD on at each floor
# (kld.min_particles), then prints per bag and variant: the mean over seeds of the APE
# RMSE over the steady part (scans from SKIP_SCANS on: the first 5 s are the start's
# transient, which the seed's initial draw dominates), its standard error, the change
# against the fixed count, and the median particle count of the steady part.
# Environment: SEEDS (default "0 1 2 3 4 5 6 7 8 9"), SKIP_SCANS (default 200),
# SEXTANT_BIN (default: a release build).
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${1:-target/acceptance/kld}"; shift || true
floors=("$@")
seeds="${SEEDS:-0 1 2 3 4 5 6 7 8 9}"
skip="${SKIP_SCANS:-200}"
[ -n "${SEXTANT_BIN:-}" ] || cargo build --release -q -p sextant-cli
bin="$(realpath "${SEXTANT_BIN:-target/release/sextant}")"
mkdir -p "$out"
printf 'kld:\n  enabled: false\n' > "$out/fixed.yaml"
variants=(fixed)
[ ${#floors[@]} -eq 0 ] && { : > "$out/kld.yaml"; variants+=(kld); }
for f in "${floors[@]}"; do
  printf 'kld:\n  min_particles: %s\n' "$f" > "$out/kld$f.yaml"
  variants+=("kld$f")
done
jobs=()
for v in "${variants[@]}"; do
  for bag in spielberg_centerline_nominal levine_corridor_loop; do
    for s in $seeds; do jobs+=("$v $bag $s"); done
  done
done
run_one() { # variant bag seed
  local v=$1 bag=$2 s=$3 map
  case $bag in
    spielberg*) map=../shared/data/maps/racetrack_Spielberg/Spielberg_map.yaml ;;
    *) map=../shared/data/maps/f1tenth_levine/levine.yaml ;;
  esac
  local seq=../shared/data/sim/$bag
  RAYON_NUM_THREADS=1 "$bin" localize --map "$map" --bag "$seq/bag" \
    --init-file "$seq/initial_pose.json" --truth "$seq/truth.tum" \
    --config "$out/$v.yaml" --seed "$s" --out "$out/$v/$bag/$s" > /dev/null 2>&1
}
export -f run_one; export bin out
printf '%s\n' "${jobs[@]}" | xargs -P 2 -L 1 bash -c 'run_one $0 $1 $2'
python3 - "$out" "$skip" "${variants[@]}" <<'PY'
import csv, glob, math, statistics, sys
out, skip, variants = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
print("| bag | variant | seeds | steady APE RMSE mean (m) | s.e. | vs fixed | median particles |")
print("|---|---|---|---|---|---|---|")
for bag in ["spielberg_centerline_nominal", "levine_corridor_loop"]:
    base = None
    for v in variants:
        ape, parts = [], []
        for f in sorted(glob.glob(f"{out}/{v}/{bag}/*/per_scan.csv")):
            rows = list(csv.DictReader(open(f)))[skip:]
            e = [float(r["err_pos_m"]) for r in rows]
            ape.append(math.sqrt(sum(x * x for x in e) / len(e)))
            parts.append(statistics.median(float(r["particles"]) for r in rows))
        if not ape:
            continue
        mean = statistics.mean(ape)
        se = statistics.stdev(ape) / math.sqrt(len(ape)) if len(ape) > 1 else float("nan")
        base = mean if base is None else base
        print(f"| {bag} | {v} | {len(ape)} | {mean:.5f} | {se:.5f} | {100 * (mean / base - 1):+.1f} % "
              f"| {statistics.median(parts):.0f} |")
PY
