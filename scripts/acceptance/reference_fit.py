#!/usr/bin/env python3
"""Which pose fits the map better: a CARMEN log's reference or a run's estimate (issue 5).

For every FLASER scan of a GMapping-corrected CARMEN log, the scan's endpoints (beams
below --max-range-m) are placed at the reference pose (the laser line's own pose) and at
the estimate of a `sextant localize` run (its per_scan.csv, paired by index), and each
placement is scored by the fraction of endpoints within --near-m of an occupied cell of
the reference map. Where the run is more than 0.1 m off its reference, it prints how
often each pose fits the map better, by size of the error: where the reference is the
worse fit to the map that was built from it, no localizer that follows the map can agree
with it.

    target/venvs/oracles/bin/python scripts/acceptance/reference_fit.py \
        LOG.gz MAP.yaml RUN/per_scan.csv [--near-m 0.1] [--max-range-m 40]

Needs numpy and Pillow (the test venv `target/venvs/oracles` has both). Beam angles as
`sextant-io`'s CARMEN reader: from -90 degrees, 180 degrees over n beams (n even) or n - 1
intervals (n odd).
"""
import argparse
import csv
import gzip
import math
import os
import re

import numpy as np
from PIL import Image


def load_map(path):
    text = open(path).read()
    field = lambda k: re.search(rf"^{k}:\s*(.+)$", text, re.M).group(1).strip()
    res = float(field("resolution"))
    origin = [float(v) for v in field("origin").strip("[]").split(",")]
    negate = int(field("negate")) if re.search(r"^negate:", text, re.M) else 0
    occ_th = float(field("occupied_thresh"))
    image = os.path.join(os.path.dirname(path), field("image"))
    v = np.asarray(Image.open(image).convert("L"), dtype=float) / 255.0
    p = v if negate else 1.0 - v
    return (p > occ_th)[::-1], res, origin  # row 0 = the bottom row (map_server)


def dilate(mask, radius_cells):
    """Cells whose centre is within radius_cells of an occupied cell's centre."""
    out = mask.copy()
    r = int(math.floor(radius_cells))
    h, w = mask.shape
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            if dx * dx + dy * dy > radius_cells * radius_cells or (dx == 0 and dy == 0):
                continue
            src = mask[max(0, -dy):h - max(0, dy), max(0, -dx):w - max(0, dx)]
            out[max(0, dy):h - max(0, -dy), max(0, dx):w - max(0, -dx)] |= src
    return out


def scans(path):
    with gzip.open(path, "rt", errors="replace") as f:
        for line in f:
            t = line.split()
            if t and t[0] == "FLASER":
                n = int(t[1])
                yield np.array(list(map(float, t[2:2 + n]))), tuple(map(float, t[2 + n:5 + n]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("map")
    ap.add_argument("per_scan")
    ap.add_argument("--near-m", type=float, default=0.1)
    ap.add_argument("--max-range-m", type=float, default=40.0)
    a = ap.parse_args()
    occ, res, origin = load_map(a.map)
    near = dilate(occ, a.near_m / res)
    h, w = near.shape
    with open(a.per_scan) as f:
        est = [(float(r["x"]), float(r["y"]), float(r["yaw"])) for r in csv.DictReader(f)]

    def fit(ranges, pose):
        n = len(ranges)
        inc = math.pi / n if n % 2 == 0 else math.pi / max(n - 1, 1)
        ok = (ranges > 0.0) & (ranges < a.max_range_m)
        ang = pose[2] - math.pi / 2 + inc * np.nonzero(ok)[0]
        x = pose[0] + ranges[ok] * np.cos(ang)
        y = pose[1] + ranges[ok] * np.sin(ang)
        i = np.floor((x - origin[0]) / res).astype(int)
        j = np.floor((y - origin[1]) / res).astype(int)
        inside = (i >= 0) & (i < w) & (j >= 0) & (j < h)
        hit = np.zeros(len(x), dtype=bool)
        hit[inside] = near[j[inside], i[inside]]
        return hit.mean() if len(hit) else float("nan")

    rows = []
    for (ranges, ref), e in zip(scans(a.log), est):
        off = math.hypot(ref[0] - e[0], ref[1] - e[1])
        rows.append((off, fit(ranges, ref), fit(ranges, e)))
    print(f"{len(rows)} scans paired; fraction of endpoints within {a.near_m} m of an "
          f"occupied cell, mean over all: reference {np.nanmean([r[1] for r in rows]):.3f}, "
          f"estimate {np.nanmean([r[2] for r in rows]):.3f}")
    print("| error vs reference | scans | reference fits better | estimate fits better | "
          "tie | mean fraction reference / estimate |")
    print("|---|---|---|---|---|---|")
    for lo, hi in [(0.1, 0.2), (0.2, 0.5), (0.5, math.inf)]:
        b = [r for r in rows if lo < r[0] <= hi]
        if not b:
            continue
        ref_better = sum(r[1] > r[2] for r in b)
        est_better = sum(r[2] > r[1] for r in b)
        print(f"| {lo}-{hi} m | {len(b)} | {ref_better} | {est_better} | "
              f"{len(b) - ref_better - est_better} | {np.nanmean([r[1] for r in b]):.3f} / "
              f"{np.nanmean([r[2] for r in b]):.3f} |")


if __name__ == "__main__":
    main()
