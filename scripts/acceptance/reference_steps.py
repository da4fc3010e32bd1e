#!/usr/bin/env python3
"""Where a GMapping-corrected CARMEN reference breaks from the log's own odometry (issue 5).

For every scan k, the reference increment P(k)^-1 (+) P(k+1) is compared with the raw
odometry increment u(k) = P(k)^-1 (+) Q(k+1) (the log's last ODOM line before the next
FLASER; see the log's SOURCE.txt). A step that differs by more than --threshold-m in one
scan is one a wheeled robot did not make. With --per-scan (a `sextant localize` per_scan.csv
of a run scored against the reference) it also reports how many of the run's large errors
follow such a step, and the RMSE over the scans that do not.

    scripts/acceptance/reference_steps.py LOG.gz [--per-scan OUT/per_scan.csv]

Standard library only.
"""
import argparse
import csv
import gzip
import math


def poses(path):
    """(P, Q): the FLASER pose of every scan, and the odometry prediction of the next one."""
    p, q, last = [], [], None
    opener = gzip.open if path.endswith(".gz") else open
    with opener(path, "rt", errors="replace") as f:
        for line in f:
            t = line.split()
            if not t:
                continue
            if t[0] == "FLASER":
                n = int(t[1])
                if p:
                    q.append(last)
                p.append(tuple(map(float, t[2 + n:5 + n])))
                last = None
            elif t[0] == "ODOM" and p:
                last = tuple(map(float, t[1:4]))
    return p, q


def rel(a, b):
    dx, dy = b[0] - a[0], b[1] - a[1]
    c, s = math.cos(a[2]), math.sin(a[2])
    return c * dx + s * dy, -s * dx + c * dy


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("log")
    ap.add_argument("--per-scan")
    ap.add_argument("--threshold-m", type=float, default=0.3)
    ap.add_argument("--after-scans", type=int, default=15)
    ap.add_argument("--error-m", type=float, default=0.3)
    a = ap.parse_args()
    p, q = poses(a.log)
    steps = []
    for k in range(len(p) - 1):
        if q[k] is None:
            continue
        u, r = rel(p[k], q[k]), rel(p[k], p[k + 1])
        d = math.hypot(r[0] - u[0], r[1] - u[1])
        if d > a.threshold_m:
            steps.append((k + 1, d))
    print(f"{len(p)} scans; reference steps off the odometry by > {a.threshold_m} m: {len(steps)}")
    for k, d in steps:
        print(f"  scan {k}: {d:.2f} m")
    if a.per_scan:
        with open(a.per_scan) as f:
            e = [float(r["err_pos_m"]) for r in csv.DictReader(f)]
        near = [False] * len(e)
        for k, _ in steps:
            for i in range(k, min(k + a.after_scans, len(e))):
                near[i] = True
        big = [i for i, x in enumerate(e) if x > a.error_m]
        rest = [x for x, n in zip(e, near) if not n]
        rmse = lambda v: math.sqrt(sum(x * x for x in v) / len(v)) if v else float("nan")
        print(f"run: RMSE {rmse(e):.4f} m over {len(e)} scans; {len(big)} scans with error > "
              f"{a.error_m} m, {sum(near[i] for i in big)} of them within {a.after_scans} scans "
              f"after such a step; RMSE over the other {len(rest)} scans {rmse(rest):.4f} m")


if __name__ == "__main__":
    main()
