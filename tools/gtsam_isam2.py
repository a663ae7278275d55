#!/usr/bin/env python3
"""GTSAM iSAM2 reference solver for a dumped problem folder (docs/problem_format.md).

Builds the problem's factor graph with GTSAM and solves it incrementally, one iSAM2 update per node:
  variables  X(i) Pose3, V(i) velocity, B(i) imuBias.ConstantBias, L(id) Point3 per base station; with range-bias
             states r(id) (constant) or r(i * 100000 + id) (per node) doubles, with the clock c(i) 2-vectors
             [offset m, drift m/s]
  node 0     priors on X0 ([rot, trans] sigmas, GTSAM's Pose3 tangent order), V0, B0; every L(id) with an isotropic
             prior of its prior_sigma_m (format 1: bs_prior_sigma_m), but for a "fixed" station (a constant, no
             variable: its ranges are CustomFactors with its position built in); PriorFactorDouble on each first bias,
             PriorFactorVector on c(0); node 0's ranges
  node j>0   ImuFactor(X(j-1), V(j-1), X(j), V(j), B(j-1)) preintegrating interval j-1 (MakeSharedU(gravity),
             gyro/acc covariance = density^2 I, integration covariance = integration_sigma^2 I), linearised at the
             latest estimate of B(j-1); BetweenFactorConstantBias(B(j-1), B(j), 0) with sigmas
             acc_rw*sqrt(T) x3, gyro_rw*sqrt(T) x3 (GTSAM's bias order is [acc, gyro]); RangeFactor3D(X(j), L(id))
             for node j's ranges. New X(j), V(j) start at pim.predict() from the latest estimate, B(j) at B(j-1)'s.
  range-error process between nodes j-1 and j (T = the interval's length): BetweenFactorDouble (random walk,
             sigma walk sqrt(T)), a CustomFactor (Gauss-Markov: r = b_j - phi b_{j-1}, phi = exp(-T / tau)), a
             CustomFactor (clock: r = c_j - Phi c_{j-1}, covariance Q; docs/measurement_models.md)
  ranges     toa / rtt: RangeFactor3D, or RangeFactorWithTransform3D with a lever arm, or
             RangeFactorWithTransformBias3D with a bias state (error d + b - rho); pseudorange (d + b + c dt - rho)
             and tdoa (d_bs - d_ref + b_bs - b_ref - tdoa) and the biases' mean constraint: CustomFactor, i.e. an
             error function and Jacobians in Python, called back by GTSAM's C++ at every linearisation
             (--custom-ranges also makes the toa factors CustomFactors, to measure what the callbacks cost).

Not modelled here: the problem's robust kernel (problem.json "range_robust_kernel"; every range is Gaussian, a
warning says so when the kernel is not "none").

Each update is timed with time.perf_counter() together with the calculateEstimate() that follows it (iSAM2 defers
part of its back-substitution to that call). An exception (e.g. IndeterminantLinearSystemException, which the
Python wrapper raises as RuntimeError) stops the run; what was estimated so far is still written.

Outputs in --out DIR:
  estimate_tum.txt  final estimate of every node, TUM `t tx ty tz qx qy qz qw` (on failure: the estimate after the
                    last successful update)
  online_tum.txt    the newest node's pose right after each update
  estimate_batch_tum.txt  with --batch-refine: the whole graph's MAP (Gauss-Newton from the final estimate)
  timing.json       per_update_ms, mean_ms, median_ms, p95_ms, max_ms, total_s, failed, failure, failed_at_node,
                    factorization, gtsam_version, num_nodes, num_updates, relinearize_threshold, relinearize_skip,
                    format_version, factors (count per kind), custom_ranges, range_bias_estimates_m (last node),
                    clock_final, batch_refine, linearize_ranges, cpu_s and max_rss_kb (this process); with --gt also ate_m, rmse_xyz_m, ate_online_m, rmse_xyz_online_m, gt_file, gt_matched

Usage: gtsam_isam2.py PROBLEM_DIR --out DIR [--factorization CHOLESKY|QR] [--gt FILE] [--max-nodes N]
                      [--custom-ranges] [--batch-refine] [--time-linearize] [--quiet]
Exit status: 0 on success, 3 if iSAM2 (or the --batch-refine Gauss-Newton) threw (outputs still written, timing.json "failed": true), other on errors.
"""
import argparse
import csv
import json
import os
import re
import resource
import sys
import time
from collections import defaultdict

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "python"))
from til_experiment import common  # noqa: E402  (evaluate(): the C++ evaluation tool)

try:
    import gtsam
    from gtsam.symbol_shorthand import B, C, L, V, X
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


FORMAT_VERSION = 2          # the newest problem format this reader knows (docs/problem_format.md)
RANGE_TYPES = ("toa", "rtt", "pseudorange", "tdoa")
BIAS_MODELS = ("none", "constant", "random_walk", "gauss_markov")
MAX_BIAS_BS_ID = 100000     # bias keys r(node * MAX_BIAS_BS_ID + bs_id)


class ProblemError(ValueError):
    pass


class Problem:
    def __init__(self, folder):
        path = os.path.join(folder, "problem.json")
        self.cfg = load_json_lenient(path)
        cfg = self.cfg
        self.version = int(cfg.get("format_version", 1))
        if self.version > FORMAT_VERSION:
            raise ProblemError("%s: format_version %d is newer than this reader (%d)" % (path, self.version,
                                                                                         FORMAT_VERSION))
        self.bias = dict({"model": "none"}, **cfg.get("range_bias", {}))
        self.clock = dict({"model": "none"}, **cfg.get("clock", {}))
        self.lever = np.array(cfg.get("lever_arm_body_m", [0.0, 0.0, 0.0]), dtype=float)
        if self.bias["model"] not in BIAS_MODELS:
            raise ProblemError("%s: range_bias.model '%s' is not one of %s" % (path, self.bias["model"],
                                                                              ", ".join(BIAS_MODELS)))
        if self.clock["model"] not in ("none", "two_state"):
            raise ProblemError("%s: clock.model '%s' is not one of none, two_state" % (path, self.clock["model"]))
        if self.lever.shape != (3,) or not np.all(np.isfinite(self.lever)):
            raise ProblemError("%s: lever_arm_body_m must be 3 finite numbers" % path)
        self.bs_ids = [int(b["id"]) for b in cfg["base_stations"]]
        if self.bias["model"] != "none":
            for i in self.bs_ids:
                if not 0 <= i < MAX_BIAS_BS_ID:
                    raise ProblemError("%s: range-bias states need base station ids in [0, %d) (id %d)" % (
                        path, MAX_BIAS_BS_ID, i))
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
        self.ranges = defaultdict(list)      # node -> [(bs_id, range, sigma, type, ref_bs_id)]
        rpath = os.path.join(folder, "ranges.csv")
        if os.path.exists(rpath):
            known = set(self.bs_ids)
            for line, r in enumerate(read_csv(rpath), start=2):
                where = "%s:%d" % (rpath, line)
                typ = r.get("type") or "toa"          # format 1 has no type column: TOA
                ref = int(r.get("ref_bs_id") or 0)
                bs_id = int(r["bs_id"])
                if typ not in RANGE_TYPES:
                    raise ProblemError("%s: type '%s' is not one of %s" % (where, typ, ", ".join(RANGE_TYPES)))
                if bs_id not in known:
                    raise ProblemError("%s: unknown bs_id %d" % (where, bs_id))
                if typ == "tdoa" and (ref not in known or ref == bs_id):
                    raise ProblemError("%s: tdoa needs a reference station other than %d, got ref_bs_id %d" % (
                        where, bs_id, ref))
                if typ == "pseudorange" and self.clock["model"] == "none":
                    raise ProblemError("%s: a pseudorange needs clock.model two_state in problem.json" % where)
                if not 0 <= int(r["node"]) < len(self.node_t):
                    raise ProblemError("%s: node %s is not in nodes.csv (0..%d)" % (where, r["node"],
                                                                                   len(self.node_t) - 1))
                sigma = float(r["sigma_m"])
                if not (sigma > 0 and np.isfinite(sigma)) or not np.isfinite(float(r["range_m"])):
                    raise ProblemError("%s: range_m and a positive sigma_m must be finite" % where)
                self.ranges[int(r["node"])].append((bs_id, float(r["range_m"]), sigma, typ, ref))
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


# ---- Factors GTSAM has no native class for: CustomFactor error functions with analytic Jacobians -------------
# Conventions: error = predicted - measured (GTSAM's h(x) - z; the project's factors use the opposite sign, which a
# Gaussian does not see). Pose3 tangent [dtheta, dt] with the body-frame retraction R Exp(dtheta), t + R dt, so the
# antenna a = t + R l moves by -R [l]x dtheta + R dt. Formulas: docs/measurement_models.md,
# include/toa_imu_localization/backend/range_factor.h and range_error_factors.h.

def _hat(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _antenna(pose, lever):
    """Antenna position in the world and its 3x6 Jacobian in the pose's tangent."""
    R = pose.rotation().matrix()
    a = pose.translation() + R @ lever
    Ja = np.hstack([-R @ _hat(lever), R])
    return a, Ja


def _distance(a, Ja, bs):
    """|a - bs|, its 1x6 Jacobian in the pose and 1x3 in the station."""
    d = a - bs
    n = float(np.linalg.norm(d))
    u = d / n if n > 0 else np.array([1.0, 0.0, 0.0])
    return n, (u @ Ja).reshape(1, 6), -u.reshape(1, 3)


def range_error(measured, lever, with_bias, with_clock, bs_fixed=None):
    """keys [X, L, (bias), (clock)]: e = |p + R l - L| + b + c dt - measured (TOA, RTT, pseudorange). With bs_fixed
    (a constant station position) the keys are [X, (bias), (clock)]."""
    first = 1 if bs_fixed is not None else 2  # the first key after the station's

    def f(this, v, H):
        ks = this.keys()
        a, Ja = _antenna(v.atPose3(ks[0]), lever)
        d, Jx, Jl = _distance(a, Ja, bs_fixed if bs_fixed is not None else v.atPoint3(ks[1]))
        e = d - measured
        k = first
        if with_bias:
            e += v.atDouble(ks[k])
            k += 1
        if with_clock:
            e += v.atVector(ks[k])[0]
        if H is not None:
            H[0] = Jx
            if bs_fixed is None:
                H[1] = Jl
            k = first
            if with_bias:
                H[k] = np.ones((1, 1))
                k += 1
            if with_clock:
                H[k] = np.array([[1.0, 0.0]])
        return np.array([e])
    return f


def tdoa_error(measured, lever, with_bias, bs_fixed=None, ref_fixed=None):
    """keys [X, L_bs, L_ref, (b_bs, b_ref)]: e = d_bs - d_ref + b_bs - b_ref - measured. A station given as a
    constant position (bs_fixed, ref_fixed) has no key."""
    i_bs = None if bs_fixed is not None else 1
    i_ref = None if ref_fixed is not None else (1 if i_bs is None else 2)
    i_b = 1 + (i_bs is not None) + (i_ref is not None)

    def f(this, v, H):
        ks = this.keys()
        a, Ja = _antenna(v.atPose3(ks[0]), lever)
        d1, Jx1, Jl1 = _distance(a, Ja, bs_fixed if i_bs is None else v.atPoint3(ks[i_bs]))
        d2, Jx2, Jl2 = _distance(a, Ja, ref_fixed if i_ref is None else v.atPoint3(ks[i_ref]))
        e = d1 - d2 - measured
        if with_bias:
            e += v.atDouble(ks[i_b]) - v.atDouble(ks[i_b + 1])
        if H is not None:
            H[0] = Jx1 - Jx2
            if i_bs is not None:
                H[i_bs] = Jl1
            if i_ref is not None:
                H[i_ref] = -Jl2
            if with_bias:
                H[i_b] = np.ones((1, 1))
                H[i_b + 1] = -np.ones((1, 1))
        return np.array([e])
    return f


def gauss_markov_error(phi, mean):
    """keys [b_{k-1}, b_k]: e = (b_k - mean) - phi (b_{k-1} - mean)."""
    def f(this, v, H):
        ks = this.keys()
        if H is not None:
            H[0] = np.array([[-phi]])
            H[1] = np.ones((1, 1))
        return np.array([(v.atDouble(ks[1]) - mean) - phi * (v.atDouble(ks[0]) - mean)])
    return f


def clock_error(T):
    """keys [c_{k-1}, c_k] (2-vectors [offset, drift]): e = c_k - Phi c_{k-1}, Phi = [1 T; 0 1]."""
    Phi = np.array([[1.0, T], [0.0, 1.0]])

    def f(this, v, H):
        ks = this.keys()
        if H is not None:
            H[0] = -Phi
            H[1] = np.eye(2)
        return v.atVector(ks[1]) - Phi @ v.atVector(ks[0])
    return f


def mean_error(n, mean):
    """keys [b_1 .. b_n]: e = (1/n) sum b_i - mean."""
    def f(this, v, H):
        ks = this.keys()
        if H is not None:
            for i in range(n):
                H[i] = np.full((1, 1), 1.0 / n)
        return np.array([sum(v.atDouble(k) for k in ks) / n - mean])
    return f


def clock_process_noise(offset_psd, drift_psd, T):
    """Q of the two-state clock over T (Brown & Hwang, 4th ed., Sec. 9.3; docs/measurement_models.md)."""
    return np.array([[offset_psd * T + drift_psd * T ** 3 / 3.0, drift_psd * T ** 2 / 2.0],
                     [drift_psd * T ** 2 / 2.0, drift_psd * T]])


def solve(prob, factorization="CHOLESKY", max_nodes=None, log=print, custom_ranges=False, batch=False,
          time_linearize=False):
    cfg = prob.cfg
    imu = cfg["imu"]
    ps = cfg["prior_sigmas"]
    ini = cfg["initial"]
    solver = cfg.get("solver", {})
    kernel = cfg.get("range_robust_kernel", {}).get("name", "none")
    if kernel != "none":
        log("gtsam_isam2: warning: the problem's range_robust_kernel '%s' is not applied; every range factor is "
            "Gaussian" % kernel)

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
    bs_sigma = {int(b["id"]): float(b.get("prior_sigma_m", cfg["bs_prior_sigma_m"])) for b in cfg["base_stations"]}
    # A fixed station (estimator setting fixed_stations) is a constant, not a variable: its ranges are CustomFactors
    # with its position built in (GTSAM's range factors all take the station as a key).
    bs_fixed = {int(b["id"]): bs_pos[int(b["id"])] for b in cfg["base_stations"] if b.get("fixed", False)}
    lever = prob.lever
    has_lever = bool(np.any(lever != 0.0))
    T_body_sensor = gtsam.Pose3(gtsam.Rot3(), lever)
    bmodel = prob.bias["model"]
    biased = bmodel != "none"
    clock_on = prob.clock["model"] == "two_state"
    mean_sigma = float(prob.bias.get("mean_sigma_m", 0.0)) if biased else 0.0
    counts = defaultdict(int)
    noise_cache = {}

    def sigma1(s):
        if s not in noise_cache:
            noise_cache[s] = gtsam.noiseModel.Isotropic.Sigma(1, s)
        return noise_cache[s]

    def bkey(node, bs_id):
        return gtsam.symbol("r", (0 if bmodel == "constant" else node) * MAX_BIAS_BS_ID + bs_id)

    def add(graph, kind, factor, count=True):
        graph.add(factor)
        if count:
            counts[kind] += 1

    def add_custom(graph, kind, noise, keys, fn, count=True):
        add(graph, kind, gtsam.CustomFactor(noise, gtsam.KeyVector(keys), fn), count)

    def add_mean(graph, i):
        if mean_sigma > 0:
            keys = [bkey(i, b) for b in prob.bs_ids]
            add_custom(graph, "bias_mean(CustomFactor)", sigma1(mean_sigma), keys, mean_error(len(keys), 0.0))

    def add_ranges(graph, i, custom=custom_ranges, types=RANGE_TYPES, count=True):
        for bs_id, rng, sigma, typ, ref in prob.ranges.get(i, []):
            if typ not in types:
                continue
            noise = sigma1(sigma)
            fixed, fixed_ref = bs_fixed.get(bs_id), bs_fixed.get(ref)
            station = [L(bs_id)] if fixed is None else []
            if typ == "tdoa":
                keys = [X(i)] + station + ([L(ref)] if fixed_ref is None else []) + (
                    [bkey(i, bs_id), bkey(i, ref)] if biased else [])
                add_custom(graph, "tdoa(CustomFactor)", noise, keys, tdoa_error(rng, lever, biased, fixed, fixed_ref),
                           count)
            elif typ == "pseudorange":
                keys = [X(i)] + station + ([bkey(i, bs_id)] if biased else []) + [C(i)]
                add_custom(graph, "pseudorange(CustomFactor)", noise, keys,
                           range_error(rng, lever, biased, True, fixed), count)
            elif custom or fixed is not None:
                keys = [X(i)] + station + ([bkey(i, bs_id)] if biased else [])
                add_custom(graph, "range(CustomFactor)", noise, keys, range_error(rng, lever, biased, False, fixed),
                           count)
            elif biased:
                add(graph, "RangeFactorWithTransformBias3D",
                    gtsam.RangeFactorWithTransformBias3D(X(i), L(bs_id), bkey(i, bs_id), rng, noise, T_body_sensor),
                    count)
            elif has_lever:
                add(graph, "RangeFactorWithTransform3D",
                    gtsam.RangeFactorWithTransform3D(X(i), L(bs_id), rng, noise, T_body_sensor), count)
            else:
                add(graph, "RangeFactor3D", gtsam.RangeFactor3D(X(i), L(bs_id), rng, noise), count)

    clock_informed = False

    def first_clock_offset(i, pose, biases):
        """The median excess of node i's pseudoranges over the predicted distance (+ bias), as the estimator starts
        the clock (estimation/estimator.cpp); None without pseudoranges. The upper median for an even count."""
        a = pose.translation() + pose.rotation().matrix() @ lever
        ex = sorted(rng - (np.linalg.norm(a - bs_pos[b]) + biases.get(b, 0.0))
                    for b, rng, _, typ, _ in prob.ranges.get(i, []) if typ == "pseudorange")
        return ex[len(ex) // 2] if ex else None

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
            add(graph, "PriorFactorPose3", gtsam.PriorFactorPose3(X(0), pose0, gtsam.noiseModel.Diagonal.Sigmas(
                np.array([ps["rot_rad"]] * 3 + [ps["pos_m"]] * 3, dtype=float))))
            add(graph, "PriorFactorVector", gtsam.PriorFactorVector(
                V(0), v0, gtsam.noiseModel.Isotropic.Sigma(3, ps["vel_mps"])))
            add(graph, "PriorFactorConstantBias", gtsam.PriorFactorConstantBias(
                B(0), b0, gtsam.noiseModel.Diagonal.Sigmas(
                    np.array([ps["bias_acc"]] * 3 + [ps["bias_gyro"]] * 3, dtype=float))))
            for bs_id, p in bs_pos.items():
                if bs_id in bs_fixed:
                    continue
                values.insert(L(bs_id), p)
                add(graph, "PriorFactorPoint3", gtsam.PriorFactorPoint3(
                    L(bs_id), p, gtsam.noiseModel.Isotropic.Sigma(3, bs_sigma[bs_id])))
            if biased:   # ranges arrive corrected by the deployment's range_bias_m: prior mean 0
                for bs_id in prob.bs_ids:
                    values.insert(bkey(0, bs_id), 0.0)
                    add(graph, "PriorFactorDouble", gtsam.PriorFactorDouble(
                        bkey(0, bs_id), 0.0, sigma1(float(prob.bias["prior_sigma_m"]))))
                add_mean(graph, 0)
            if clock_on:
                c0 = np.zeros(2)
                off = first_clock_offset(0, pose0, {})
                if off is not None:
                    c0[0] = off
                    clock_informed = True
                values.insert(C(0), c0)
                add(graph, "PriorFactorVector", gtsam.PriorFactorVector(C(0), np.zeros(2), gtsam.noiseModel.Diagonal.Sigmas(
                    np.array([prob.clock["prior_offset_sigma_m"], prob.clock["prior_drift_sigma_mps"]], dtype=float))))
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
            add(graph, "ImuFactor", gtsam.ImuFactor(X(i), V(i), X(j), V(j), B(i), pim))
            bias_sigmas = np.array([imu["acc_random_walk"] * np.sqrt(T)] * 3 +
                                   [imu["gyro_random_walk"] * np.sqrt(T)] * 3, dtype=float)
            add(graph, "BetweenFactorConstantBias", gtsam.BetweenFactorConstantBias(
                B(i), B(j), gtsam.imuBias.ConstantBias(), gtsam.noiseModel.Diagonal.Sigmas(bias_sigmas)))
            pred = pim.predict(gtsam.NavState(x_i, v_i), b_i)
            values.insert(X(j), pred.pose())
            values.insert(V(j), pred.velocity())
            values.insert(B(j), b_i)
            # The range-error processes over the interval, as the estimator discretises them (T >= 1e-6 s).
            Tp = max(T, 1e-6)
            newest_bias = {b: estimate.atDouble(bkey(i, b)) for b in prob.bs_ids} if biased else {}
            if bmodel in ("random_walk", "gauss_markov"):
                for bs_id in prob.bs_ids:
                    a, b = bkey(i, bs_id), bkey(j, bs_id)
                    if bmodel == "random_walk":
                        values.insert(b, newest_bias[bs_id])
                        add(graph, "BetweenFactorDouble", gtsam.BetweenFactorDouble(
                            a, b, 0.0, sigma1(float(prob.bias["walk_m_per_sqrt_s"]) * np.sqrt(Tp))))
                    else:
                        phi = float(np.exp(-Tp / float(prob.bias["tau_s"])))
                        sw = float(prob.bias["prior_sigma_m"]) * np.sqrt(1.0 - phi * phi)
                        values.insert(b, phi * newest_bias[bs_id])
                        add_custom(graph, "gauss_markov(CustomFactor)", sigma1(sw), [a, b], gauss_markov_error(phi, 0.0))
                add_mean(graph, j)
            if clock_on:
                c = estimate.atVector(C(i))
                cj = np.array([c[0] + Tp * c[1], c[1]])
                if not clock_informed:
                    off = first_clock_offset(j, pred.pose(), newest_bias)
                    if off is not None:
                        cj[0] = off
                        clock_informed = True
                values.insert(C(j), cj)
                Q = clock_process_noise(float(prob.clock["offset_psd"]), float(prob.clock["drift_psd"]), Tp)
                add_custom(graph, "clock(CustomFactor)", gtsam.noiseModel.Gaussian.Covariance(Q), [C(i), C(j)],
                           clock_error(Tp))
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
    batch_info, batch_final = None, None
    if batch and estimate is not None:
        # The MAP of the whole graph iSAM2 holds: Gauss-Newton from iSAM2's estimate (not timed), the counterpart
        # of the estimator's final refinement; two solvers of the same problem must agree here.
        gn = gtsam.GaussNewtonParams()
        gn.setMaxIterations(20)
        gn.setRelativeErrorTol(1e-10)
        gn.setAbsoluteErrorTol(1e-12)
        gn.setLinearSolverType("MULTIFRONTAL_QR" if factorization == "QR" else "MULTIFRONTAL_CHOLESKY")
        graph_all = isam.getFactorsUnsafe()
        opt = gtsam.GaussNewtonOptimizer(graph_all, estimate, gn)
        t0 = time.perf_counter()
        try:
            result = opt.optimize()
        except Exception as e:  # an indeterminate system, as in iSAM2
            result = None
            batch_info = {"failed": True, "failure": "%s: %s" % (type(e).__name__, str(e).strip())}
            log("gtsam_isam2: batch refinement failed: " + batch_info["failure"])
        if result is not None:
            batch_info = {"failed": False, "iterations": int(opt.iterations()),
                          "error_before": float(graph_all.error(estimate)),
                          "error_after": float(graph_all.error(result)), "time_s": time.perf_counter() - t0,
                          "range_bias_estimates_m": {str(b): result.atDouble(bkey(done - 1, b)) for b in prob.bs_ids}
                          if biased else {},
                          "clock_final": list(map(float, result.atVector(C(done - 1)))) if clock_on else None}
            batch_final = [pose_to_tum(prob.node_t[k], result.atPose3(X(k))) for k in range(done)]
    linearize = None
    if time_linearize and estimate is not None:
        # The cost of one linearisation of each TOA / RTT range factor at the final estimate, GTSAM's native class
        # against the same factor as a CustomFactor (Python error function): the best of 5 passes over all of them.
        linearize = {}
        for name, custom in (("native", False), ("custom_factor", True)):
            g = gtsam.NonlinearFactorGraph()
            for k in range(done):
                add_ranges(g, k, custom=custom, types=("toa", "rtt"), count=False)
            if g.size() == 0:
                linearize = None
                break
            best = float("inf")
            for _ in range(5):
                t0 = time.perf_counter()
                g.linearize(estimate)
                best = min(best, time.perf_counter() - t0)
            linearize[name + "_us_per_factor"] = best / g.size() * 1e6
            linearize["factors"] = int(g.size())
        if linearize:
            linearize["ratio"] = linearize["custom_factor_us_per_factor"] / linearize["native_us_per_factor"]
    timing = {"per_update_ms": per_update_ms}
    timing.update(stats_ms(per_update_ms))
    timing.update({"failed": failure is not None, "failure": failure, "failed_at_node": failed_at,
                   "factorization": factorization, "gtsam_version": gtsam_version(), "num_nodes": n,
                   "num_updates": done,
                   "relinearize_threshold": float(solver.get("relinearize_threshold", 0.1)),
                   "relinearize_skip": int(solver.get("relinearize_skip", 1)),
                   "format_version": prob.version, "factors": dict(sorted(counts.items())),
                   "custom_ranges": bool(custom_ranges),
                   "range_bias_estimates_m": ({str(b): estimate.atDouble(bkey(done - 1, b)) for b in prob.bs_ids}
                                              if biased and estimate else {}),
                   "clock_final": list(map(float, estimate.atVector(C(done - 1)))) if clock_on and estimate else None,
                   "batch_refine": batch_info, "linearize_ranges": linearize,
                   "timed": "isam.update + isam.calculateEstimate() (all variables), time.perf_counter"})
    return final, online, timing, batch_final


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
    ap.add_argument("--custom-ranges", action="store_true",
                    help="TOA / RTT ranges as CustomFactor (Python error function) instead of GTSAM's native range "
                         "factors: the same graph, to measure what the Python callbacks cost")
    ap.add_argument("--batch-refine", action="store_true",
                    help="after the last update, Gauss-Newton on the whole graph from iSAM2's estimate (untimed): "
                         "estimate_batch_tum.txt and timing.json batch_refine (the MAP, to compare solvers)")
    ap.add_argument("--time-linearize", action="store_true",
                    help="after the run, time one linearisation of every TOA / RTT range factor at the final "
                         "estimate, native against CustomFactor: timing.json linearize_ranges")
    ap.add_argument("--quiet", action="store_true", help="no summary line")
    a = ap.parse_args(argv)

    try:
        prob = Problem(a.problem)
    except (ProblemError, OSError, KeyError, ValueError) as e:
        print("gtsam_isam2: %s: %s" % (a.problem, e), file=sys.stderr)
        return 2
    final, online, timing, batch_final = solve(prob, a.factorization, a.max_nodes,
                                               log=lambda s: print(s, file=sys.stderr),
                                               custom_ranges=a.custom_ranges, batch=a.batch_refine,
                                               time_linearize=a.time_linearize)
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "estimate_tum.txt"), "w") as f:
        f.writelines(final)
    with open(os.path.join(a.out, "online_tum.txt"), "w") as f:
        f.writelines(online)
    if batch_final is not None:
        with open(os.path.join(a.out, "estimate_batch_tum.txt"), "w") as f:
            f.writelines(batch_final)

    if a.gt:
        # Position errors from the C++ evaluation (scripts/evaluate, docs/evaluation.md): unaligned, nearest
        # ground-truth pose within --max-dt.
        timing["gt_file"] = os.path.abspath(a.gt)
        for name, suffix in (("estimate_tum.txt", ""), ("online_tum.txt", "_online")):
            path = os.path.join(a.out, name)
            m = None
            if os.path.getsize(path) > 0:
                try:
                    m = common.evaluate(path, a.gt, max_dt=a.max_dt)
                except common.ExperimentError as e:
                    print("gtsam_isam2: no ATE for %s: %s" % (path, e), file=sys.stderr)
            timing["ate%s_m" % suffix] = m["ate_m"] if m else None
            timing["rmse_xyz%s_m" % suffix] = m["rmse_xyz_m"] if m else None
            if not suffix:
                timing["gt_matched"] = m["count"] if m else 0
    # This process's CPU time (user + system, from its start: the interpreter and imports included) and peak memory.
    ru = resource.getrusage(resource.RUSAGE_SELF)
    timing["cpu_s"] = ru.ru_utime + ru.ru_stime
    timing["max_rss_kb"] = ru.ru_maxrss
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
    return 3 if timing["failed"] or (timing["batch_refine"] or {}).get("failed") else 0


if __name__ == "__main__":
    sys.exit(main())
