"""What the suites share: the project's paths, the C++ tools, offline_run cells and their results, the C++
evaluation, GTSAM on a dumped problem, formatting.

Every trajectory error comes from the C++ evaluation (offline_run's metrics.json, paper_cell's records, or the
evaluate tool through evaluate()), never from Python code of its own.
"""
import json
import os
import math
import statistics
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BUILD = os.environ.get("TIL_BUILD_DIR", os.path.join(ROOT, "build"))
BIN = os.path.join(BUILD, "devel", "lib", "toa_imu_localization")
VENV_PY = os.path.join(ROOT, ".venv", "bin", "python")
DEFAULT_DATA = os.environ.get("TIL_EUROC_DIR", os.path.join(ROOT, "data", "euroc_V1_01_easy"))
DEFAULT_BS_FILE = os.path.join(ROOT, "config", "base_stations.yaml")
SCENARIOS = [("quadriga_industrial_los", "QuaDRiGa"), ("3gpp_38901_indoor_los", "3GPP"),
             ("mmmagic_indoor_los", "mmMAGIC")]
REAL_ESTIMATORS = ["graph", "eskf", "pf", "multilateration"]
REAL_KEYS = ("ate_smoothed_m", "ate_online_m", "ate_odometry_m")


class ExperimentError(RuntimeError):
    """A suite that cannot run or finish: the message says why (the command exits 1)."""


class UsageError(ExperimentError):
    """A command line that cannot run (the command exits 2)."""


def parse_settings(pairs):
    """The --set KEY=VALUE arguments of a suite as an ordered dict (UsageError on a malformed one)."""
    out = {}
    for kv in pairs or []:
        k, eq, v = kv.partition("=")
        if not eq or not k:
            raise UsageError("--set expects KEY=VALUE, got '%s'" % kv)
        out[k] = v
    return out


ROS_GRAPH_KEYS = ("smoother_window_s", "refine_history")


def ros_graph_settings():
    """The graph settings in which the ROS nodes differ from offline_run's defaults, from config/estimator.yaml (the
    bounded mode's smoother_window_s, the node's refine_history): offline runs compared with ROS runs use them.
    `python3 -m til_experiment.common` prints them as offline_run's --set arguments (the shell tests' form)."""
    out = {}
    with open(os.path.join(ROOT, "config", "estimator.yaml")) as f:
        for line in f:
            key = line.split(":", 1)[0]
            if key in ROS_GRAPH_KEYS:
                out[key] = line.split(":", 1)[1].split("#")[0].strip()
    missing = [k for k in ROS_GRAPH_KEYS if k not in out]
    if missing:
        raise ExperimentError("config/estimator.yaml has no %s" % ", ".join(missing))
    return out


def tool(name):
    """Path of the C++ tool NAME, built first if it is missing (scripts/* wrappers rebuild it when sources change)."""
    path = os.path.join(BIN, name)
    if not os.path.exists(path):
        r = subprocess.run(["bash", "-c", 'source "$0/scripts/lib/common.sh" && til_build "$1"', ROOT, name],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, universal_newlines=True)
        if r.returncode != 0 or not os.path.exists(path):
            raise ExperimentError("cannot build %s: %s" % (path, r.stderr.strip()[-2000:]))
    return path


def offline_cell(name, out, estimator="graph", data=None, num_bs=5, seed=1, scenario=None, mode=None,
                 range_sigma=None, duration=0.0, settings=None, extra=(), bs_file=None, meta=None, ok_exits=(0,)):
    """A cell running offline_run into OUT (num_bs None: every station of the deployment). GTSAM: scripts/offline_run
    takes the steps (the graph's run dumps the problem, gtsam_isam2.py solves it, the tool reports the estimate).
    OK_EXITS: the exit codes that are a result to cache (the real-flight suites add 1: a run that wrote its outputs
    but diverged or could not use the measurements)."""
    from .engine import Cell
    exe = os.path.join(ROOT, "scripts", "offline_run") if estimator == "gtsam" else tool("offline_run")
    cmd = [exe, "--estimator", estimator, "--seed", str(seed), "--out", out, "--quiet"]
    if num_bs is not None:
        cmd += ["--num-bs", str(num_bs)]
    if data:
        cmd += ["--data", os.path.abspath(data)]
    if bs_file:
        cmd += ["--bs-file", os.path.abspath(bs_file)]
    if scenario:
        cmd += ["--scenario", scenario, "--mode", mode or "paper"]
    if range_sigma is not None:
        cmd += ["--range-sigma", str(range_sigma)]
    if duration:
        cmd += ["--duration", str(duration)]
    for k, v in (settings or {}).items():
        cmd += ["--set", "%s=%s" % (k, v)]
    cmd += list(extra)
    deps = [tool("offline_run"), os.path.join(ROOT, "config")]
    if estimator == "gtsam":
        deps += [os.path.join(ROOT, "tools", "gtsam_isam2.py")]
    if data is None:
        deps.append(DEFAULT_DATA)
    return Cell(name, out, [cmd], ok_exits=ok_exits, deps=deps, meta=meta)


def offline_result(r):
    """offline_run's result from a cell's result R: exit, wall_s, cpu_s, max_rss_mb, stderr and metrics (its
    metrics.json when it exited 0, else None)."""
    res = dict(r)
    res["metrics"] = load_json(os.path.join(r["out"], "metrics.json")) if r["exit"] == 0 else None
    return res


def check_run(r):
    """ExperimentError with offline_run's own message unless the run r (of offline_result()) succeeded."""
    if r["exit"] != 0:
        raise ExperimentError("offline_run failed (exit %d) for %s: %s" % (r["exit"], r["out"], r["stderr"]))


def offline_progress(done, total, cell, r):
    """The engine's progress line of an offline_run cell: its name, ATE smoothed / online or why it has none."""
    what = "exit %d%s" % (r["exit"], (": " + r["stderr"].splitlines()[-1][:160]) if r["stderr"].strip() else "")
    if r["exit"] == 0:
        try:
            with open(os.path.join(r["out"], "metrics.json")) as f:
                m = json.load(f)
            what = "ATE %s / %s m" % (fmt(m.get("ate_smoothed_m"), 4), fmt(m.get("ate_online_m"), 4))
        except (OSError, ValueError):
            pass
    print("[%d/%d] %s: %s%s" % (done, total, cell.name, what, " (cached)" if r.get("cached") else ""), flush=True)


def run_offline_cells(cells, eng):
    """Run offline_run CELLS with the engine options ENG ({workers, scheduler, use_cache}); their
    offline_result()s, in order, with a progress line per cell."""
    from .engine import run_cells
    return [offline_result(r) for r in run_cells(cells, progress=offline_progress, **eng)]


def evaluate(est, gt, max_dt=0.02, align=False, csv=None):
    """The C++ evaluation record (tools/evaluate.cpp, docs/evaluation.md) of trajectory file EST against ground truth
    GT (file or dataset folder). ExperimentError with evaluate's message if it fails (e.g. no overlap)."""
    cmd = [tool("evaluate"), "--gt", gt, "--est", est, "--max-dt", repr(max_dt)] + (["--align"] if align else [])
    if csv:
        cmd += ["--csv", csv]
    p = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, universal_newlines=True)
    if p.returncode != 0:
        raise ExperimentError(p.stderr.strip() or "evaluate failed (exit %d)" % p.returncode)
    return json.loads(p.stdout)


def solve_gtsam(problem, out_dir, gt=None, factorizations=("CHOLESKY", "QR"), extra=()):
    """GTSAM iSAM2 (tools/gtsam_isam2.py, .venv) on a dumped problem, trying the factorisations in order until one
    does not throw; out_dir(FACTORIZATION) names each one's output folder. Returns (timing.json of the last one
    tried, with "factorization", and notes about the ones that threw)."""
    if not os.path.exists(VENV_PY):
        raise ExperimentError("GTSAM needs the project's Python environment %s: run scripts/install_deps" % VENV_PY)
    notes, t = [], None
    for fact in factorizations:
        gdir = out_dir(fact)
        cmd = [VENV_PY, os.path.join(ROOT, "tools", "gtsam_isam2.py"), problem, "--out", gdir, "--factorization", fact,
               "--quiet"] + (["--gt", gt] if gt else []) + list(extra)
        r = subprocess.run(cmd)
        if r.returncode not in (0, 3):
            raise ExperimentError("gtsam_isam2.py failed (%d) for %s" % (r.returncode, gdir))
        t = load_json(os.path.join(gdir, "timing.json"))
        t["factorization"] = fact
        if not t.get("failed"):
            break
        notes.append("GTSAM iSAM2 with %s threw at node %s (%s); " % (fact, t.get("failed_at_node"),
                                                                     (t.get("failure") or "")[:120]))
    return t, notes


def read_tum_positions(path, decimals=3):
    """The positions of a TUM trajectory file (stamp x y z qx qy qz qw) by stamp rounded to DECIMALS places (ms:
    the stamps of the same epochs written by two runs compare equal)."""
    d = {}
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = line.split()
            d[round(float(v[0]), decimals)] = tuple(map(float, v[1:4]))
    return d


def load_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise ExperimentError("%s: %s" % (path, e))


def write_json(path, doc, indent=1):
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(doc, f, indent=indent)
    os.replace(tmp, path)


def find_groundtruth(data_dir):
    """Path of the ground-truth file of a dataset folder (the C++ loadGroundTruth's search order), or None."""
    for cand in ("mav0/state_groundtruth_estimate0/data.csv", "state_groundtruth_estimate0/data.csv",
                 "groundtruth_ns.csv", "groundtruth.csv"):
        p = os.path.join(data_dir, cand)
        if os.path.exists(p):
            return p
    return None


def grid(axes):
    """Every combination of the axes (a dict name -> list of values, in order), as dicts, first axis slowest."""
    import itertools
    keys = list(axes)
    return [dict(zip(keys, values)) for values in itertools.product(*[axes[k] for k in keys])]


def mean(xs):
    xs = [x for x in xs if x is not None]
    return statistics.mean(xs) if xs else None


def fmt(x, d=3):
    """A figure for a report or a progress line: d decimals; n/a, inf or %.2g where a run gave none, a
    non-finite or an absurd one (a diverged estimate), so that printing it never stops a sweep."""
    if x is None:
        return "n/a"
    if isinstance(x, float):
        if not math.isfinite(x):
            return "inf" if x > 0 else ("-inf" if x < 0 else "nan")
        return "%.*f" % (d, x) if abs(x) < 1e4 else "%.2g" % x
    return str(x)


def matplotlib_pyplot():
    """matplotlib.pyplot on the Agg backend; ExperimentError naming the package when it is missing."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise ExperimentError("matplotlib is missing (scripts/install_deps installs it)")
    return plt


def cells_figure(path, cells, labels, title):
    """A bar chart of the smoothed / online / odometry ATE of CELLS (those with a result), LABELS[i] under cell i."""
    plt = matplotlib_pyplot()
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(cells) + 2), 4.2))
    w = 0.27
    for j, (k, label) in enumerate(zip(REAL_KEYS, ("smoothed", "online", "odometry"))):
        ys = [c[k] if c[k] is not None else float("nan") for c in cells]
        ax.bar([i + (j - 1) * w for i in range(len(cells))], ys, w, label=label)
    ax.set_xticks(range(len(cells)))
    ax.set_xticklabels(labels, fontsize=7)
    ax.set_ylabel("ATE [m]")
    ax.set_title(title, fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def eprint(*a):
    print(*a, file=sys.stderr, flush=True)


if __name__ == "__main__":
    print(" ".join("--set %s=%s" % kv for kv in ros_graph_settings().items()))
