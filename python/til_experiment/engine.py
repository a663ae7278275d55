"""The experiment engine's runner: cells, their cache, and where they run.

A cell is the unit of work of every suite: one or more commands run in order (C++ tools, or a script such as
scripts/offline_run) writing into the cell's own folder. Each cell's result is cached in that folder
(`cell.json`) under a key made of its commands and the identity (size, modification time) of every file they
name or depend on (the tools, the data, the configuration), so a sweep that is interrupted, or run again with some
cells changed, runs only the cells whose inputs changed.

Cells run on a local pool of worker threads, each waiting on its cell's processes (the default: as many workers as
logical CPUs), or on an existing Dask distributed cluster (`scheduler=ADDRESS`). Dask workers run the same commands
on their own machine: they must see the project's build and data at the same paths (a shared file system, as on a
cluster's nodes). The package travels to the scheduler and the workers with the tasks (Client.upload_file); the
runner needs only the standard library there.

Standard library only, but for `dask.distributed` when a scheduler is given.
"""
import concurrent.futures
import hashlib
import json
import os
import shutil
import subprocess
import tempfile
import time
import uuid
import zipfile

CACHE_FILE = "cell.json"
CACHE_VERSION = 1


class Cell:
    """NAME (for progress and errors), OUT (its folder, created), STEPS (argv lists run in order; the cell stops at the
    first exit code not in OK_EXITS), DEPS (more files or folders its result depends on, beside those its argv
    names), ENV (extra environment variables)."""

    def __init__(self, name, out, steps, ok_exits=(0,), deps=(), env=None, meta=None):
        self.name, self.out = name, os.path.abspath(out)
        self.steps = [[str(x) for x in s] for s in steps]
        self.ok_exits = tuple(ok_exits)
        self.deps = [os.path.abspath(d) for d in deps]
        self.env = dict(env or {})
        self.meta = meta or {}  # the suite's own description of the cell (not part of the key)

    def spec(self):
        return {"name": self.name, "out": self.out, "steps": self.steps, "ok_exits": list(self.ok_exits),
                "deps": self.deps, "env": self.env}


def _identity(path, budget=2000):
    """(kind, size, mtime_ns) of a file; for a folder, those of the files under it (at most BUDGET), sorted."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    if not os.path.isdir(path):
        return [os.path.getsize(path), st.st_mtime_ns]
    out = []
    for root, dirs, files in os.walk(path):
        dirs.sort()
        for f in sorted(files):
            p = os.path.join(root, f)
            try:
                s = os.stat(p)
            except OSError:
                continue
            out.append([os.path.relpath(p, path), s.st_size, s.st_mtime_ns])
            if len(out) >= budget:
                return out
    return out


def cell_key(spec):
    """The cache key of a cell: its commands, environment and the identity of every existing path they name (not
    the cell's own folder), and of its declared dependencies."""
    paths = set(spec["deps"])
    for step in spec["steps"]:
        for arg in step:
            for part in {arg, arg.split("=", 1)[-1]}:  # a path, or the value of KEY=PATH
                if os.path.isabs(part) and os.path.exists(part) and not os.path.abspath(part).startswith(spec["out"]):
                    paths.add(os.path.abspath(part))
    ident = {p: _identity(p) for p in sorted(paths)}
    blob = json.dumps({"v": CACHE_VERSION, "steps": spec["steps"], "env": spec["env"], "ok": spec["ok_exits"],
                       "inputs": ident}, sort_keys=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def _cached(spec, key):
    try:
        with open(os.path.join(spec["out"], CACHE_FILE)) as f:
            c = json.load(f)
    except (OSError, ValueError):
        return None
    if c.get("key") != key or c.get("result", {}).get("exit") not in spec["ok_exits"]:
        return None
    r = dict(c["result"])
    r["cached"] = True
    return r


def run_cell(spec, use_cache=True):
    """Run one cell (a spec() dict) unless its cached result is valid. Returns a dict: name, out, exit (of the last
    step run), wall_s, cpu_s and max_rss_mb (summed / maximal over the steps' processes, from wait4), stderr (the
    last lines of the failing or last step, warnings left out), cached, host."""
    key = cell_key(spec)
    if use_cache:
        r = _cached(spec, key)
        if r is not None:
            return r
    os.makedirs(spec["out"], exist_ok=True)
    try:
        os.remove(os.path.join(spec["out"], CACHE_FILE))
    except OSError:
        pass
    env = dict(os.environ)
    env.update(spec["env"])
    res = {"name": spec["name"], "out": spec["out"], "exit": 0, "wall_s": 0.0, "cpu_s": 0.0, "max_rss_mb": 0.0,
           "stderr": "", "cached": False, "host": os.uname().nodename}
    t0 = time.time()
    for step in spec["steps"]:
        with tempfile.TemporaryFile(mode="w+") as err:
            try:
                p = subprocess.Popen(step, stdout=subprocess.DEVNULL, stderr=err, env=env)
            except OSError as e:
                res.update(exit=127, stderr="cannot run %s: %s" % (step[0], e))
                break
            _, status, ru = os.wait4(p.pid, 0)
            p.returncode = os.waitstatus_to_exitcode(status)  # reaped here: Popen must not wait for it again
            err.seek(0)
            lines = [l for l in err.read().splitlines() if not l.startswith("warning: ")]
        res["exit"] = os.waitstatus_to_exitcode(status)
        res["cpu_s"] += ru.ru_utime + ru.ru_stime
        res["max_rss_mb"] = max(res["max_rss_mb"], ru.ru_maxrss / 1024.0)
        res["stderr"] = "\n".join(lines[-5:])
        if res["exit"] not in spec["ok_exits"]:
            break
    res["wall_s"] = time.time() - t0
    if res["exit"] in spec["ok_exits"]:
        tmp = os.path.join(spec["out"], CACHE_FILE + ".tmp")
        with open(tmp, "w") as f:
            json.dump({"key": key, "spec": spec, "result": res}, f, indent=1)
        os.replace(tmp, os.path.join(spec["out"], CACHE_FILE))
    return res


def default_workers():
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1))


def run_cells(cells, workers=None, scheduler=None, use_cache=True, progress=None):
    """Run CELLS (a list of Cell) and return their results in the same order. WORKERS: local cells at a time
    (default: the logical CPUs); SCHEDULER: the address of a Dask distributed scheduler to run them on instead.
    PROGRESS(done, total, cell, result) is called after each cell, from the calling thread."""
    specs = [c.spec() for c in cells]
    results = [None] * len(cells)
    done = 0
    if not specs:
        return results
    if scheduler:
        futures, client = _dask_submit(specs, scheduler, use_cache)
        from dask.distributed import as_completed
        index = {f.key: i for i, f in enumerate(futures)}
        try:
            for f in as_completed(futures):
                i = index[f.key]
                results[i] = f.result()
                done += 1
                if progress:
                    progress(done, len(cells), cells[i], results[i])
        finally:
            client.close()
        return results
    n = max(1, min(workers or default_workers(), len(specs)))
    with concurrent.futures.ThreadPoolExecutor(max_workers=n) as pool:
        futs = {pool.submit(run_cell, s, use_cache): i for i, s in enumerate(specs)}
        for f in concurrent.futures.as_completed(futs):
            i = futs[f]
            results[i] = f.result()
            done += 1
            if progress:
                progress(done, len(cells), cells[i], results[i])
    return results


def _dask_submit(specs, scheduler, use_cache):
    try:
        from dask.distributed import Client
    except ImportError as e:
        raise RuntimeError("--scheduler needs dask.distributed in the Python environment (scripts/install_deps "
                           "installs it into .venv): %s" % e)
    client = Client(scheduler, timeout="30s")
    # The scheduler and the workers need not have this package: it travels to them as a zip (Client.upload_file,
    # Dask's way of shipping local code); the runner itself needs only the standard library there.
    pkg = os.path.dirname(os.path.abspath(__file__))
    zdir = tempfile.mkdtemp(prefix="til_experiment_")
    zpath = os.path.join(zdir, "til_experiment_%s.zip" % uuid.uuid4().hex[:8])
    with zipfile.ZipFile(zpath, "w") as z:
        for f in sorted(os.listdir(pkg)):
            if f.endswith(".py"):
                z.write(os.path.join(pkg, f), "til_experiment/" + f)
    try:
        client.upload_file(zpath)  # on sys.path of the scheduler and of every worker
    finally:
        shutil.rmtree(zdir, ignore_errors=True)
    # A cell is a side effect (its folder), not a value to share: a key of its own per run.
    run = uuid.uuid4().hex[:8]
    futures = [client.submit(run_cell, s, use_cache, key="cell-%s-%d" % (run, i)) for i, s in enumerate(specs)]
    return futures, client
