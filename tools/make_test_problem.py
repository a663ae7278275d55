#!/usr/bin/env python3
"""Build a problem folder (docs/problem_format.md) from real EuRoC V1_01 IMU and ground truth, with simulated ranges.

The problem is the paper's set-up with idealised radio: nodes every 0.1 s on IMU stamps starting at the first
ground-truth stamp, the IMU samples between consecutive nodes as that interval's samples, and at every second node
(0, 2, 4, ...) one range to each of the first K base stations of the deployment file (--bs-file), equal to the true distance plus N(0, sigma^2).
The first node's pose comes from ground truth, its velocity from a central difference of ground-truth positions,
the initial bias is zero. It exists to exercise tools/gtsam_isam2.py without the C++ offline runner.

Usage:
  make_test_problem.py --out DIR [--euroc DIR] [--bs-file FILE] [--num-bs K] [--sigma S] [--seed N] [--duration S]
                       [--node-period S] [--integration-sigma X]

Writes DIR/problem.json, DIR/nodes.csv, DIR/imu_intervals.csv, DIR/ranges.csv (node times are absolute EuRoC
seconds, so the estimates can be compared with the EuRoC ground truth directly). Random draws: one
numpy.random.default_rng(seed).normal per range, in file order (node ascending, then base station ascending).
"""
import argparse
import json
import os
import sys

import numpy as np
import yaml

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
# EuRoC ADIS16448 (imu0 sensor.yaml)
IMU_NOISE = {"gyro_noise_density": 1.6968e-4, "acc_noise_density": 2.0e-3,
             "gyro_random_walk": 1.9393e-5, "acc_random_walk": 3.0e-3}
DEFAULT_EUROC = os.path.join(ROOT, "data", "euroc_V1_01_easy")


def load_stations(path):
    """[(id, (x, y, z))] of a deployment file, in file order (format: config/base_stations.yaml; the C++ loader,
    common/deployment.h, is the strict one; this reads only the two fields a problem needs)."""
    with open(path) as f:
        doc = yaml.safe_load(f)
    try:
        return [(int(s["id"]), tuple(float(x) for x in s["position_m"])) for s in doc["base_stations"]]
    except (KeyError, TypeError, ValueError) as e:
        sys.exit("make_test_problem: %s: not a deployment file (%s)" % (path, e))


def load_asl(path, ncols):
    """EuRoC ASL CSV -> (int64 ns stamps, float array of the next ncols columns)."""
    stamps, vals = [], []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            parts = line.split(",")
            stamps.append(int(parts[0]))
            vals.append([float(x) for x in parts[1:1 + ncols]])
    return np.array(stamps, dtype=np.int64), np.array(vals, dtype=float)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", required=True, help="output problem folder (created)")
    ap.add_argument("--euroc", default=os.environ.get("TIL_EUROC_DIR", DEFAULT_EUROC),
                    help="folder with imu0.csv and groundtruth_ns.csv (default: $TIL_EUROC_DIR or "
                         "data/euroc_V1_01_easy of the repository)")
    ap.add_argument("--bs-file", default=os.path.join(ROOT, "config", "base_stations.yaml"),
                    help="deployment file (default: config/base_stations.yaml, the paper's five stations)")
    ap.add_argument("--num-bs", type=int, default=5, help="use the first K base stations of --bs-file (default 5)")
    ap.add_argument("--sigma", type=float, default=0.18, help="range noise std in metres (default 0.18)")
    ap.add_argument("--seed", type=int, default=1, help="random seed of the range noise (default 1)")
    ap.add_argument("--duration", type=float, default=None,
                    help="seconds of data after the first ground-truth stamp (default: all)")
    ap.add_argument("--node-period", type=float, default=0.1, help="node spacing in seconds (default 0.1)")
    ap.add_argument("--integration-sigma", type=float, default=1e-4,
                    help="IMU integration sigma written to problem.json (default 1e-4)")
    a = ap.parse_args(argv)
    stations = load_stations(a.bs_file)
    if not 1 <= a.num_bs <= len(stations):
        ap.error("--num-bs must be 1..%d (the stations of %s)" % (len(stations), a.bs_file))

    imu_t, imu = load_asl(os.path.join(a.euroc, "imu0.csv"), 6)          # w xyz, a xyz
    gt_t, gt = load_asl(os.path.join(a.euroc, "groundtruth_ns.csv"), 7)   # p xyz, q wxyz

    # Node stamps: the IMU stamp nearest to t0 + k * period, t0 = first ground-truth stamp.
    period_ns = int(round(a.node_period * 1e9))
    t0 = gt_t[0]
    t_end = min(gt_t[-1], imu_t[-1])
    if a.duration is not None:
        t_end = min(t_end, t0 + int(round(a.duration * 1e9)))
    node_imu_idx = []
    k = 0
    while t0 + k * period_ns <= t_end:
        target = t0 + k * period_ns
        j = int(np.searchsorted(imu_t, target))
        if j > 0 and (j == len(imu_t) or target - imu_t[j - 1] <= imu_t[j] - target):
            j -= 1
        if node_imu_idx and j <= node_imu_idx[-1]:
            sys.exit("make_test_problem: IMU too sparse for the node period")
        node_imu_idx.append(j)
        k += 1
    node_t = imu_t[node_imu_idx]
    if len(node_t) < 2:
        sys.exit("make_test_problem: fewer than two nodes; increase --duration")

    # Ground truth at node stamps (groundtruth_ns stamps are IMU stamps; take the nearest and check it).
    gi = np.clip(np.searchsorted(gt_t, node_t), 0, len(gt_t) - 1)
    gi_prev = np.clip(gi - 1, 0, len(gt_t) - 1)
    use_prev = np.abs(gt_t[gi_prev] - node_t) < np.abs(gt_t[gi] - node_t)
    gi = np.where(use_prev, gi_prev, gi)
    if np.max(np.abs(gt_t[gi] - node_t)) > 1_000_000:
        sys.exit("make_test_problem: a node has no ground truth within 1 ms")
    p_true = gt[gi, 0:3]

    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "nodes.csv"), "w") as f:
        f.write("index,t_s\n")
        for i, t in enumerate(node_t):
            f.write("%d,%d.%09d\n" % (i, t // 1_000_000_000, t % 1_000_000_000))

    # Interval i: samples from node i's IMU stamp up to (not including) node i+1's, each held until the next stamp.
    with open(os.path.join(a.out, "imu_intervals.csv"), "w") as f:
        f.write("interval,dt_s,wx,wy,wz,ax,ay,az\n")
        for i in range(len(node_t) - 1):
            for s in range(node_imu_idx[i], node_imu_idx[i + 1]):
                dt = (imu_t[s + 1] - imu_t[s]) * 1e-9
                w = imu[s]
                f.write("%d,%.9f,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n" % (i, dt, *w))

    rng = np.random.default_rng(a.seed)
    bs = stations[:a.num_bs]
    with open(os.path.join(a.out, "ranges.csv"), "w") as f:
        f.write("node,bs_id,range_m,sigma_m\n")
        for i in range(0, len(node_t), 2):
            for bs_id, pb in bs:
                d = float(np.linalg.norm(p_true[i] - np.array(pb))) + rng.normal(0.0, a.sigma)
                f.write("%d,%d,%.9f,%.6g\n" % (i, bs_id, d, a.sigma))

    # Initial velocity: central difference of ground-truth positions over +-25 ms around node 0 (one-sided at the
    # start of the ground truth).
    g0 = gi[0]
    lo, hi = max(g0 - 5, 0), min(g0 + 5, len(gt_t) - 1)
    v0 = (gt[hi, 0:3] - gt[lo, 0:3]) / ((gt_t[hi] - gt_t[lo]) * 1e-9)
    q0 = gt[g0, 3:7]
    problem = {
        "gravity_mps2": 9.81,
        "imu": dict(IMU_NOISE, integration_sigma=a.integration_sigma),
        "base_stations": [{"id": bs_id, "p": list(pb)} for bs_id, pb in bs],
        "bs_prior_sigma_m": 0.001,
        "initial": {"t_s": float(node_t[0] * 1e-9), "q_wxyz": [float(x) for x in q0 / np.linalg.norm(q0)],
                    "p": [float(x) for x in gt[g0, 0:3]], "v": [float(x) for x in v0],
                    "bias_gyro": [0.0, 0.0, 0.0], "bias_acc": [0.0, 0.0, 0.0]},
        "prior_sigmas": {"rot_rad": 0.01, "pos_m": 0.01, "vel_mps": 0.01, "bias_gyro": 0.1, "bias_acc": 0.1},
        "solver": {"relinearize_threshold": 0.1, "relinearize_skip": 1},
        "source": {"generator": "tools/make_test_problem.py", "euroc": os.path.abspath(a.euroc),
                   "num_bs": a.num_bs, "sigma_m": a.sigma, "seed": a.seed, "duration_s": a.duration},
    }
    with open(os.path.join(a.out, "problem.json"), "w") as f:
        json.dump(problem, f, indent=2)
        f.write("\n")
    print("make_test_problem: %d nodes, %d intervals, %d ranges (%d BSs, sigma %.3g m, seed %d) -> %s"
          % (len(node_t), len(node_t) - 1, len(range(0, len(node_t), 2)) * len(bs), len(bs), a.sigma, a.seed,
             a.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
