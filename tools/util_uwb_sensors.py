#!/usr/bin/env python3
"""What the onboard sensors of UTIL UWB flights tell, checked against the Vicon ground truth (evaluation only).

For each flight folder under DIR that has gt_pose.csv, over its airborne part (ground truth 0.3 m above the floor):
- accelerometer: the measured horizontal specific force (body x, y; 1 s means) against the one the ground truth
  gives (its positions twice differentiated after a 1 s smoothing, plus gravity, turned into the body frame):
  the measured mean, the ground truth's spread, and the rms of their difference;
- gyroscope: the in-flight mean rate against the ground truth's mean rate (attitude change over the flight);
- barometer (baro.csv): altitude error after the floor offset (from the rest before take-off) is removed;
- downward laser (tof.csv, 0 < range < 4 m): error of the range against the height, median removed.

Usage: .venv/bin/python tools/util_uwb_sensors.py ../shared/data/util_uwb   (docs/util_uwb.md quotes its output)
"""
import argparse
import os
import sys

import numpy as np

G = 9.81


def load(path):
    return np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


def rot(q):
    """Rotation matrices (N, 3, 3), body to world, of Hamilton quaternions qx, qy, qz, qw."""
    q = q / np.linalg.norm(q, axis=1)[:, None]
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def smooth(a, n):
    """Centred moving average of n samples along axis 0 (edges: shorter windows)."""
    k = np.ones(n) / n
    if a.ndim == 1:
        return np.convolve(a, k, mode="same") / np.convolve(np.ones_like(a), k, mode="same")
    return np.stack([smooth(a[:, i], n) for i in range(a.shape[1])], 1)


def flight(d):
    gt = load(os.path.join(d, "gt_pose.csv"))
    imu = load(os.path.join(d, "imu.csv"))
    dt = 0.01
    t = np.arange(gt[0, 0] + 1.0, gt[-1, 0] - 1.0, dt)
    p = np.stack([np.interp(t, gt[:, 0], gt[:, i]) for i in (1, 2, 3)], 1)
    floor = np.median(gt[gt[:, 0] < gt[0, 0] + 0.5, 3])
    air = p[:, 2] > floor + 0.3
    if air.sum() < 200:
        return None
    ps = smooth(p, 100)
    acc_world = np.gradient(np.gradient(ps, dt, axis=0), dt, axis=0)
    R = rot(np.stack([np.interp(t, gt[:, 0], gt[:, i]) for i in (4, 5, 6, 7)], 1))
    f_true = np.einsum("nji,nj->ni", R, acc_world + np.array([0.0, 0.0, G]))  # R^T (a + g)
    f_meas = smooth(np.stack([np.interp(t, imu[:, 0], imu[:, i]) for i in (1, 2, 3)], 1), 100)
    out = {"airborne_s": air.sum() * dt,
           "acc_meas_mean": f_meas[air, :2].mean(0),
           "acc_true_std": f_true[air, :2].std(0),
           "acc_err_rms": np.sqrt(((f_meas[air, :2] - f_true[air, :2]) ** 2).mean(0))}
    # Gyro: the in-flight mean rate against the ground truth's (the rotation from the first airborne attitude to
    # the last, small-angle, over the airborne time).
    ia = np.flatnonzero(air)
    a, b = ia[0], ia[-1]
    dR = R[a].T @ R[b]
    ang = np.array([dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]) / 2.0
    m = (imu[:, 0] >= t[a]) & (imu[:, 0] <= t[b])
    out["gyro_mean"] = imu[m, 4:7].mean(0)
    out["gyro_true_mean"] = ang / (t[b] - t[a])
    bp = os.path.join(d, "baro.csv")
    if os.path.exists(bp):
        baro = load(bp)
        z = np.interp(baro[:, 0], gt[:, 0], gt[:, 3])
        rest = z < floor + 0.05
        off = np.median(baro[rest, 1] - z[rest]) if rest.any() else np.median(baro[:, 1] - z)
        e = baro[:, 1] - off - z
        ab = z > floor + 0.3
        out["baro_rms"] = np.sqrt((e[ab] ** 2).mean())
        out["baro_mean"] = e[ab].mean()
    tp = os.path.join(d, "tof.csv")
    if os.path.exists(tp):
        tof = load(tp)
        z = np.interp(tof[:, 0], gt[:, 0], gt[:, 3]) - floor
        ok = (tof[:, 1] > 0) & (tof[:, 1] < 4.0) & (z > 0.3)
        e = tof[ok, 1] - z[ok]
        out["laser_rms"] = np.sqrt(((e - np.median(e)) ** 2).mean())
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dir", help="a folder of UTIL flight folders (or one flight folder)")
    a = ap.parse_args()
    if os.path.exists(os.path.join(a.dir, "imu.csv")):
        folders = [a.dir]
    else:
        folders = sorted(os.path.join(a.dir, f) for f in os.listdir(a.dir)
                         if os.path.exists(os.path.join(a.dir, f, "gt_pose.csv")))
    if not folders:
        sys.exit("no flight folder with gt_pose.csv under " + a.dir)
    def fmt(v, f="%+.2f"):
        return "/".join(f % x for x in v)
    print("| flight | airborne [s] | acc x/y measured mean [m/s^2] | truth's std | rms measured - truth | "
          "gyro mean [rad/s] | truth's mean | baro rms (mean) [m] | laser rms [m] |")
    print("|---|---|---|---|---|---|---|---|---|")
    for d in folders:
        r = flight(d)
        if r is None:
            print("| %s | not airborne | | | | | | | |" % os.path.basename(d))
            continue
        baro = "%.3f (%+.2f)" % (r["baro_rms"], r["baro_mean"]) if "baro_rms" in r else "no baro.csv"
        laser = "%.3f" % r["laser_rms"] if "laser_rms" in r else "no tof.csv"
        print("| %s | %.1f | %s | %s | %s | %s | %s | %s | %s |" % (
            os.path.basename(d), r["airborne_s"], fmt(r["acc_meas_mean"]), fmt(r["acc_true_std"], "%.2f"),
            fmt(r["acc_err_rms"], "%.2f"), fmt(r["gyro_mean"], "%+.4f"), fmt(r["gyro_true_mean"], "%+.4f"), baro, laser))


if __name__ == "__main__":
    main()
