#!/usr/bin/env python3
"""Range-bias estimates against the position error they absorb (docs/measurement_models.md, "What bias states cost").

A position offset dp changes the distance to station i by u_i . dp (u_i the unit vector from the station to the
antenna); a bias beta_i = -u_i . dp puts every range back where it was, so the ranges alone cannot tell the two
apart. This compares, at the last node of an offline_run result that has ground truth, the estimated biases
(metrics.json "range_bias_estimates_m") with -u_i . e, e the node's position error against the ground truth (the
nearest ground-truth pose, stamps in seconds); with --average (constant biases), with the average of -u_i . e over
every node that has ground truth. The comparison only; errors of a whole trajectory come from the C++
evaluation (metrics.json).

Usage: scripts/range_bias_projection --run DIR --groundtruth FILE [--bs-file config/base_stations.yaml] [--average]
  DIR          an offline_run --out folder with range bias states (metrics.json, smoothed_tum.txt)
  FILE         TUM ground truth ("t x y z qx qy qz qw", '#' comments), e.g. data/euroc_V1_01_easy/groundtruth.csv
Runs with Debian's /usr/bin/python3 (python3-yaml).
"""
import argparse
import bisect
import json
import math
import os
import sys

import yaml


def read_tum(path):
    rows = []
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith('#'):
                continue
            v = line.replace(',', ' ').split()
            if len(v) < 4:
                sys.exit(f"{path}: a line with fewer than 4 columns: {line[:60]}")
            rows.append([float(x) for x in v[:4]])
    if not rows:
        sys.exit(f"{path}: no poses")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('--run', required=True)
    ap.add_argument('--groundtruth', required=True)
    ap.add_argument('--bs-file', default=os.path.join(os.path.dirname(__file__), '..', 'config', 'base_stations.yaml'))
    ap.add_argument('--max-dt', type=float, default=0.02, help='ground truth within this of the node [s] (0.02)')
    ap.add_argument('--average', action='store_true', help='average -u.e over all nodes (constant biases)')
    a = ap.parse_args()
    for name in ('metrics.json', 'smoothed_tum.txt'):
        if not os.path.isfile(os.path.join(a.run, name)):
            sys.exit(f"{a.run}: no {name} (not an offline_run --out folder?)")
    if not os.path.isfile(a.groundtruth):
        sys.exit(f"{a.groundtruth}: no such file")
    with open(os.path.join(a.run, 'metrics.json')) as f:
        m = json.load(f)
    biases = {int(k): v for k, v in m.get('range_bias_estimates_m', {}).items()}
    if not biases:
        sys.exit(f"{a.run}/metrics.json: no range_bias_estimates_m (a run without range bias states?)")
    with open(a.bs_file) as f:
        stations = {int(s['id']): [float(x) for x in s['position_m']] for s in yaml.safe_load(f)['base_stations']}
    missing = [i for i in biases if i not in stations]
    if missing:
        sys.exit(f"{a.bs_file}: no station with id {missing}")
    est = read_tum(os.path.join(a.run, 'smoothed_tum.txt'))
    gt = read_tum(a.groundtruth)
    gt_t = [r[0] for r in gt]
    def truth_at(t):
        j = bisect.bisect_left(gt_t, t)
        k = min((k for k in (j - 1, j) if 0 <= k < len(gt)), key=lambda k: abs(gt_t[k] - t))
        return gt[k][1:4] if abs(gt_t[k] - t) <= a.max_dt else None

    def projections(node, p):
        e = [node[1 + c] - p[c] for c in range(3)]
        out = {}
        for i in biases:
            d = [p[c] - stations[i][c] for c in range(3)]
            n = math.sqrt(sum(x * x for x in d))
            out[i] = (-sum(d[c] / n * e[c] for c in range(3)), d[2] / n)
        return e, out

    # The biases are those of the last node; take the last node that has ground truth within max_dt (a slowly
    # varying bias hardly changes over the few nodes in between). --average: every node with ground truth.
    nodes = [(n, truth_at(n[0])) for n in (est if a.average else reversed(est))]
    nodes = [(n, p) for n, p in nodes if p is not None]
    if not nodes:
        sys.exit("no node with ground truth within --max-dt")
    if not a.average:
        nodes = nodes[:1]
    e_sum, proj, uz = [0.0] * 3, {i: 0.0 for i in biases}, {i: 0.0 for i in biases}
    for node, p in nodes:
        e, pr = projections(node, p)
        for c in range(3):
            e_sum[c] += e[c] / len(nodes)
        for i in biases:
            proj[i] += pr[i][0] / len(nodes)
            uz[i] += pr[i][1] / len(nodes)
    what = f"mean over {len(nodes)} nodes" if a.average else f"node t = {nodes[0][0][0]:.3f} s"
    print(f"{what}: position error [{e_sum[0]:+.3f} {e_sum[1]:+.3f} {e_sum[2]:+.3f}] m")
    print("station  u_z     bias estimate [m]  -u.e [m]  difference [m]")
    for i in sorted(biases):
        print(f"{i:7d}  {uz[i]:+.3f}  {biases[i]:+17.3f}  {proj[i]:+8.3f}  {biases[i] - proj[i]:+.3f}")
    mean_b = sum(biases.values()) / len(biases)
    print(f"mean bias {mean_b:+.3f} m")


if __name__ == '__main__':
    main()
