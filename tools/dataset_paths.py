"""Where a dataset folder keeps its ground truth (the same search order as the C++ loadGroundTruth)."""
import os

GROUNDTRUTH_CANDIDATES = ("mav0/state_groundtruth_estimate0/data.csv", "state_groundtruth_estimate0/data.csv",
                          "groundtruth_ns.csv", "groundtruth.csv")


def find_groundtruth(data_dir):
    """Path of the ground-truth file of a dataset folder, or None."""
    for cand in GROUNDTRUTH_CANDIDATES:
        p = os.path.join(data_dir, cand)
        if os.path.exists(p):
            return p
    return None
