#!/usr/bin/env python3
"""Unaligned trajectory error of an estimate against ground truth (pure numpy).

Each estimated pose is associated with the temporally closest ground-truth pose; pairs more than --max-dt apart
are dropped. No alignment of any kind is applied (the paper's ATE: the estimate's frame is the world frame).

  ate_m       RMSE of the 3D position error, sqrt(mean ||p_est - p_gt||^2)
  rmse_xyz_m  per-axis RMSE [E_x, E_y, E_z]

Files: TUM (`t tx ty tz qx qy qz qw`, whitespace separated, t in seconds) or EuRoC ASL CSV
(`#timestamp [ns],px,py,pz,qw,qx,qy,qz,...`, comma separated, t in ns). The format is detected from the first data
line (commas -> ASL).

Usage: traj_metrics.py EST GT [--max-dt 0.02]   (prints a JSON object)
"""
import argparse
import json
import sys

import numpy as np


def load_trajectory(path):
    """Return (t [s] float64 array, positions Nx3, quaternions Nx4 in x y z w)."""
    rows, asl = [], None
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            if asl is None:
                asl = "," in line
            parts = line.split(",") if asl else line.split()
            if asl:
                t = int(parts[0]) * 1e-9
                p = [float(x) for x in parts[1:4]]
                qw, qx, qy, qz = (float(x) for x in parts[4:8])
                q = [qx, qy, qz, qw]
            else:
                t = float(parts[0])
                p = [float(x) for x in parts[1:4]]
                q = [float(x) for x in parts[4:8]]
            rows.append([t] + p + q)
    if not rows:
        raise ValueError("%s: no poses" % path)
    a = np.array(rows, dtype=float)
    order = np.argsort(a[:, 0], kind="stable")
    a = a[order]
    return a[:, 0], a[:, 1:4], a[:, 4:8]


def associate(t_est, t_gt, max_dt=0.02):
    """Indices (i_est, i_gt) of each estimate and its temporally closest ground truth, within max_dt seconds."""
    j = np.clip(np.searchsorted(t_gt, t_est), 0, len(t_gt) - 1)
    jp = np.clip(j - 1, 0, len(t_gt) - 1)
    j = np.where(np.abs(t_gt[jp] - t_est) < np.abs(t_gt[j] - t_est), jp, j)
    ok = np.abs(t_gt[j] - t_est) <= max_dt
    return np.nonzero(ok)[0], j[ok]


def position_errors(t_est, p_est, t_gt, p_gt, max_dt=0.02):
    """Dict with ate_m, rmse_xyz_m, max_err_m, matched, total for the position error (unaligned)."""
    ie, ig = associate(t_est, t_gt, max_dt)
    res = {"matched": int(len(ie)), "total": int(len(t_est))}
    if len(ie) == 0:
        res.update(ate_m=None, rmse_xyz_m=None, max_err_m=None)
        return res
    e = p_est[ie] - p_gt[ig]
    res["ate_m"] = float(np.sqrt(np.mean(np.sum(e * e, axis=1))))
    res["rmse_xyz_m"] = [float(x) for x in np.sqrt(np.mean(e * e, axis=0))]
    res["max_err_m"] = float(np.max(np.linalg.norm(e, axis=1)))
    return res


def evaluate_files(est_path, gt_path, max_dt=0.02):
    t_e, p_e, _ = load_trajectory(est_path)
    t_g, p_g, _ = load_trajectory(gt_path)
    return position_errors(t_e, p_e, t_g, p_g, max_dt)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("est", help="estimate (TUM or EuRoC ASL CSV)")
    ap.add_argument("gt", help="ground truth (TUM or EuRoC ASL CSV)")
    ap.add_argument("--max-dt", type=float, default=0.02, help="association tolerance in seconds (default 0.02)")
    a = ap.parse_args(argv)
    print(json.dumps(evaluate_files(a.est, a.gt, a.max_dt), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
