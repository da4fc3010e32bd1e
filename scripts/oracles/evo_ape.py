#!/usr/bin/env python3
"""Oracle: evo's APE (translation part, no alignment, no scale) of ESTIMATE against TRUTH,
as ../shared/peers/evo/ape.py computes it; prints JSON {"rmse", "max", "pairs"}.

    evo_ape.py TRUTH.tum ESTIMATE.tum [MAX_DIFF_S]
"""
import json
import sys

from evo.core import metrics, sync
from evo.tools import file_interface


def main():
    ref = file_interface.read_tum_trajectory_file(sys.argv[1])
    est = file_interface.read_tum_trajectory_file(sys.argv[2])
    max_diff = float(sys.argv[3]) if len(sys.argv) > 3 else 0.01
    ref, est = sync.associate_trajectories(ref, est, max_diff=max_diff)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    stats = ape.get_all_statistics()
    print(json.dumps({"rmse": stats["rmse"], "max": stats["max"], "pairs": ref.num_poses}))


if __name__ == "__main__":
    main()
