#!/usr/bin/env python3
"""GTSAM iSAM2 reference solver for a dumped problem folder (docs/problem_format.md).

Builds the paper's factor graph with GTSAM and solves it incrementally, one iSAM2 update per node:
  variables  X(i) Pose3, V(i) velocity, B(i) imuBias.ConstantBias, L(id) Point3 per base station
  node 0     priors on X0 ([rot, trans] sigmas, GTSAM's Pose3 tangent order), V0, B0; every L(id) with an isotropic
             prior of bs_prior_sigma_m; node 0's ranges
  node j>0   ImuFactor(X(j-1), V(j-1), X(j), V(j), B(j-1)) preintegrating interval j-1 (MakeSharedU(gravity),
             gyro/acc covariance = density^2 I, integration covariance = integration_sigma^2 I), linearised at the
             latest estimate of B(j-1); BetweenFactorConstantBias(B(j-1), B(j), 0) with sigmas
             acc_rw*sqrt(T) x3, gyro_rw*sqrt(T) x3 (GTSAM's bias order is [acc, gyro]); RangeFactor3D(X(j), L(id))
             for node j's ranges. New X(j), V(j) start at pim.predict() from the latest estimate, B(j) at B(j-1)'s.

Each update is timed with time.perf_counter() together with the calculateEstimate() that follows it (iSAM2 defers
part of its back-substitution to that call). An exception (e.g. IndeterminantLinearSystemException, which the
Python wrapper raises as RuntimeError) stops the run; what was estimated so far is still written.

Outputs in --out DIR:
  estimate_tum.txt  final estimate of every node, TUM `t tx ty tz qx qy qz qw` (on failure: the estimate after the
                    last successful update)
  online_tum.txt    the newest node's pose right after each update
  timing.json       per_update_ms, mean_ms, median_ms, p95_ms, max_ms, total_s, failed, failure, failed_at_node,
                    factorization, gtsam_version, num_nodes, num_updates, relinearize_threshold, relinearize_skip;
                    with --gt also ate_m, rmse_xyz_m, ate_online_m, rmse_xyz_online_m, gt_file, gt_matched

Usage: gtsam_isam2.py PROBLEM_DIR --out DIR [--factorization CHOLESKY|QR] [--gt FILE] [--max-nodes N] [--quiet]
Exit status: 0 on success, 3 if iSAM2 threw (outputs still written, timing.json "failed": true), other on errors.
"""
import argparse
import csv
import json
import os
import re
import sys
import time
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sweep  # noqa: E402  (evaluate(): the C++ evaluation tool)

try:
    import gtsam
    from gtsam.symbol_shorthand import B, L, V, X
except ImportError as e:  # pragma: no cover
    sys.exit("gtsam_isam2: cannot import gtsam (%s); run it with the project's .venv/bin/python "
             "(scripts/install_deps creates it)" % e)


def gtsam_version():
    try:
        from importlib.metadata import version
        return version("gtsam")
    except Exception:
        return getattr(gtsam, "__version__", None)


def load_json_lenient(path):
    """problem.json; tolerates // comments like the example in docs/problem_format.md."""
    with open(path) as f:
        text = f.read()
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return json.loads(re.sub(r"//[^\n]*", "", text))


def read_csv(path):
    with open(path, newline="") as f:
        return [row for row in csv.DictReader(f)]


class Problem:
    def __init__(self, folder):
        self.cfg = load_json_lenient(os.path.join(folder, "problem.json"))
        nodes = read_csv(os.path.join(folder, "nodes.csv"))
        nodes.sort(key=lambda r: int(r["index"]))
        self.node_t = [float(r["t_s"]) for r in nodes]
        if [int(r["index"]) for r in nodes] != list(range(len(nodes))):
            raise ValueError("nodes.csv: indices must be 0..N-1")
        self.intervals = defaultdict(list)   # interval -> [(dt, omega(3), acc(3))] in file order
        for r in read_csv(os.path.join(folder, "imu_intervals.csv")):
            self.intervals[int(r["interval"])].append(
                (float(r["dt_s"]), np.array([float(r["wx"]), float(r["wy"]), float(r["wz"])]),
                 np.array([float(r["ax"]), float(r["ay"]), float(r["az"])])))
        self.ranges = defaultdict(list)      # node -> [(bs_id, range, sigma)]
        rpath = os.path.join(folder, "ranges.csv")
        if os.path.exists(rpath):
            for r in read_csv(rpath):
                self.ranges[int(r["node"])].append((int(r["bs_id"]), float(r["range_m"]), float(r["sigma_m"])))
        for i in range(len(self.node_t) - 1):
            if not self.intervals.get(i):
                raise ValueError("imu_intervals.csv: interval %d has no samples" % i)


def pose_to_tum(t, pose):
    p = pose.translation()
    q = pose.rotation().toQuaternion()
    return "%.9f %.9f %.9f %.9f %.9f %.9f %.9f %.9f\n" % (t, p[0], p[1], p[2], q.x(), q.y(), q.z(), q.w())


def stats_ms(per_update_ms):
    a = np.array(per_update_ms, dtype=float)
    if a.size == 0:
        return {"mean_ms": None, "median_ms": None, "p95_ms": None, "max_ms": None, "total_s": 0.0}
    return {"mean_ms": float(a.mean()), "median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)),
            "max_ms": float(a.max()), "total_s": float(a.sum() / 1000.0)}


def solve(prob, factorization="CHOLESKY", max_nodes=None, log=print):
    cfg = prob.cfg
    imu = cfg["imu"]
    ps = cfg["prior_sigmas"]
    ini = cfg["initial"]
    solver = cfg.get("solver", {})

    params = gtsam.ISAM2Params()
    params.setRelinearizeThreshold(float(solver.get("relinearize_threshold", 0.1)))
    params.relinearizeSkip = int(solver.get("relinearize_skip", 1))
    params.setFactorization(factorization)
    isam = gtsam.ISAM2(params)

    pim_params = gtsam.PreintegrationParams.MakeSharedU(float(cfg["gravity_mps2"]))
    pim_params.setGyroscopeCovariance(float(imu["gyro_noise_density"]) ** 2 * np.eye(3))
    pim_params.setAccelerometerCovariance(float(imu["acc_noise_density"]) ** 2 * np.eye(3))
    pim_params.setIntegrationCovariance(float(imu["integration_sigma"]) ** 2 * np.eye(3))

    bs_pos = {int(b["id"]): np.array(b["p"], dtype=float) for b in cfg["base_stations"]}
    bs_noise = gtsam.noiseModel.Isotropic.Sigma(3, float(cfg["bs_prior_sigma_m"]))
    range_noise = {}

    def add_ranges(graph, i):
        for bs_id, rng, sigma in prob.ranges.get(i, []):
            if bs_id not in bs_pos:
                raise ValueError("ranges.csv: unknown bs_id %d" % bs_id)
            if sigma not in range_noise:
                range_noise[sigma] = gtsam.noiseModel.Isotropic.Sigma(1, sigma)
            graph.add(gtsam.RangeFactor3D(X(i), L(bs_id), rng, range_noise[sigma]))

    n = len(prob.node_t) if max_nodes is None else min(max_nodes, len(prob.node_t))
    per_update_ms, online = [], []
    failure = None
    failed_at = None
    estimate = None

    for j in range(n):
        graph = gtsam.NonlinearFactorGraph()
        values = gtsam.Values()
        if j == 0:
            qw, qx, qy, qz = ini["q_wxyz"]
            pose0 = gtsam.Pose3(gtsam.Rot3.Quaternion(qw, qx, qy, qz), np.array(ini["p"], dtype=float))
            v0 = np.array(ini["v"], dtype=float)
            b0 = gtsam.imuBias.ConstantBias(np.array(ini.get("bias_acc", [0, 0, 0]), dtype=float),
                                            np.array(ini.get("bias_gyro", [0, 0, 0]), dtype=float))
            values.insert(X(0), pose0)
            values.insert(V(0), v0)
            values.insert(B(0), b0)
            graph.add(gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Diagonal.Sigmas(
                np.array([ps["rot_rad"]] * 3 + [ps["pos_m"]] * 3, dtype=float))))
            graph.add(gtsam.PriorFactorVector(V(0), v0, gtsam.noiseModel.Isotropic.Sigma(3, ps["vel_mps"])))
            graph.add(gtsam.PriorFactorConstantBias(B(0), b0, gtsam.noiseModel.Diagonal.Sigmas(
                np.array([ps["bias_acc"]] * 3 + [ps["bias_gyro"]] * 3, dtype=float))))
            for bs_id, p in bs_pos.items():
                values.insert(L(bs_id), p)
                graph.add(gtsam.PriorFactorPoint3(L(bs_id), p, bs_noise))
        else:
            i = j - 1
            x_i = estimate.atPose3(X(i))
            v_i = estimate.atVector(V(i))
            b_i = estimate.atConstantBias(B(i))
            pim = gtsam.PreintegratedImuMeasurements(pim_params, b_i)
            T = 0.0
            for dt, w, acc in prob.intervals[i]:
                pim.integrateMeasurement(acc, w, dt)   # note the argument order: acc, omega, dt
                T += dt
            graph.add(gtsam.ImuFactor(X(i), V(i), X(j), V(j), B(i), pim))
            bias_sigmas = np.array([imu["acc_random_walk"] * np.sqrt(T)] * 3 +
                                   [imu["gyro_random_walk"] * np.sqrt(T)] * 3, dtype=float)
            graph.add(gtsam.BetweenFactorConstantBias(B(i), B(j), gtsam.imuBias.ConstantBias(),
                                                      gtsam.noiseModel.Diagonal.Sigmas(bias_sigmas)))
            pred = pim.predict(gtsam.NavState(x_i, v_i), b_i)
            values.insert(X(j), pred.pose())
            values.insert(V(j), pred.velocity())
            values.insert(B(j), b_i)
        add_ranges(graph, j)

        try:
            t0 = time.perf_counter()
            isam.update(graph, values)
            est = isam.calculateEstimate()
            dt_ms = (time.perf_counter() - t0) * 1000.0
        except Exception as e:  # IndeterminantLinearSystemException arrives as RuntimeError
            failure = "%s: %s" % (type(e).__name__, str(e).strip())
            failed_at = j
            log("gtsam_isam2: update of node %d failed: %s" % (j, failure))
            break
        estimate = est
        per_update_ms.append(dt_ms)
        online.append(pose_to_tum(prob.node_t[j], estimate.atPose3(X(j))))

    done = len(per_update_ms)
    final = [pose_to_tum(prob.node_t[k], estimate.atPose3(X(k))) for k in range(done)] if estimate else []
    timing = {"per_update_ms": per_update_ms}
    timing.update(stats_ms(per_update_ms))
    timing.update({"failed": failure is not None, "failure": failure, "failed_at_node": failed_at,
                   "factorization": factorization, "gtsam_version": gtsam_version(), "num_nodes": n,
                   "num_updates": done,
                   "relinearize_threshold": float(solver.get("relinearize_threshold", 0.1)),
                   "relinearize_skip": int(solver.get("relinearize_skip", 1)),
                   "timed": "isam.update + isam.calculateEstimate() (all variables), time.perf_counter"})
    return final, online, timing


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("problem", help="problem folder (problem.json, nodes.csv, imu_intervals.csv, ranges.csv)")
    ap.add_argument("--out", required=True, help="output folder (created)")
    ap.add_argument("--factorization", default="CHOLESKY", type=str.upper, choices=["CHOLESKY", "QR"],
                    help="iSAM2 linear factorisation (default CHOLESKY; QR is slower but survives the "
                         "ill-conditioned cases)")
    ap.add_argument("--gt", help="ground truth (TUM or EuRoC ASL CSV): adds ATE / per-axis RMSE to timing.json")
    ap.add_argument("--max-dt", type=float, default=0.02, help="ground-truth association tolerance, s (0.02)")
    ap.add_argument("--max-nodes", type=int, default=None, help="only the first N nodes")
    ap.add_argument("--quiet", action="store_true", help="no summary line")
    a = ap.parse_args(argv)

    prob = Problem(a.problem)
    final, online, timing = solve(prob, a.factorization, a.max_nodes, log=lambda s: print(s, file=sys.stderr))
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "estimate_tum.txt"), "w") as f:
        f.writelines(final)
    with open(os.path.join(a.out, "online_tum.txt"), "w") as f:
        f.writelines(online)

    if a.gt:
        # Position errors from the C++ evaluation (scripts/evaluate, docs/evaluation.md): unaligned, nearest
        # ground-truth pose within --max-dt.
        timing["gt_file"] = os.path.abspath(a.gt)
        for name, suffix in (("estimate_tum.txt", ""), ("online_tum.txt", "_online")):
            path = os.path.join(a.out, name)
            m = None
            if os.path.getsize(path) > 0:
                try:
                    m = sweep.evaluate(path, a.gt, max_dt=a.max_dt)
                except sweep.SweepError as e:
                    print("gtsam_isam2: no ATE for %s: %s" % (path, e), file=sys.stderr)
            timing["ate%s_m" % suffix] = m["ate_m"] if m else None
            timing["rmse_xyz%s_m" % suffix] = m["rmse_xyz_m"] if m else None
            if not suffix:
                timing["gt_matched"] = m["count"] if m else 0
    with open(os.path.join(a.out, "timing.json"), "w") as f:
        json.dump(timing, f, indent=1)
        f.write("\n")

    if not a.quiet:
        msg = "gtsam_isam2 [%s]: %d/%d updates, mean %.2f ms, median %.2f ms, p95 %.2f ms, max %.2f ms, total %.2f s" % (
            a.factorization, timing["num_updates"], timing["num_nodes"], timing["mean_ms"] or 0,
            timing["median_ms"] or 0, timing["p95_ms"] or 0, timing["max_ms"] or 0, timing["total_s"])
        if timing.get("ate_m") is not None:
            msg += ", ATE %.3f m (xyz %s), online ATE %.3f m" % (
                timing["ate_m"], " ".join("%.3f" % x for x in timing["rmse_xyz_m"]), timing["ate_online_m"])
        if timing["failed"]:
            msg += ", FAILED at node %d" % timing["failed_at_node"]
        print(msg)
    return 3 if timing["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
