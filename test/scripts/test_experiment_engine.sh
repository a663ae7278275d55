#!/usr/bin/env bash
# The experiment engine (python/til_experiment): the runner's unit tests (order, exit codes, the cache, a local
# Dask cluster; test/python/test_engine.py), then the paper suite's quick set on a local Dask cluster of two worker
# processes (scripts/experiment --scheduler ADDRESS) against the same set on the local pool: the same records.
# Needs the project's .venv with dask.distributed (scripts/install_deps).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
export TIL_BUILD_DIR=${TIL_BUILD_DIR:-$root/build}
euroc=${TIL_EUROC_DIR:-$root/data/euroc_V1_01_easy}
py=$root/.venv/bin/python
fail() { echo "test_experiment_engine: FAIL: $*" >&2; exit 1; }
"$py" -c "import dask.distributed" 2>/dev/null \
  || fail "no dask.distributed in $root/.venv (scripts/install_deps installs it)"
tmp=$(mktemp -d)
cluster_pid=""
trap 'for p in $cluster_pid; do kill -- -"$p" 2>/dev/null; done; sleep 0.5; [ -n "${TIL_KEEP_TMP:-}" ] || rm -rf "$tmp"' EXIT

"$py" -W error::ResourceWarning "$root/test/python/test_engine.py" 2>&1 | tail -12
[ "${PIPESTATUS[0]}" -eq 0 ] || fail "test/python/test_engine.py"

# A local cluster: a scheduler and two single-threaded worker processes, started without the package on their
# path (the engine sends its runner to the workers), each in a session of its own so that the trap ends them.
env -u PYTHONPATH setsid "$root/.venv/bin/dask" scheduler --host 127.0.0.1 --port 0 --no-dashboard \
  --scheduler-file "$tmp/scheduler.json" >"$tmp/scheduler.log" 2>&1 &
cluster_pid="$!"
for _ in $(seq 120); do [ -s "$tmp/scheduler.json" ] && break; sleep 0.5; done
[ -s "$tmp/scheduler.json" ] || { cat "$tmp/scheduler.log" >&2; fail "the Dask scheduler did not start"; }
env -u PYTHONPATH setsid "$root/.venv/bin/dask" worker --scheduler-file "$tmp/scheduler.json" --nworkers 2 \
  --nthreads 1 --no-dashboard --local-directory "$tmp/dask-workers" >"$tmp/workers.log" 2>&1 &
cluster_pid="$cluster_pid $!"
for _ in $(seq 120); do [ "$(grep -c 'Registered to' "$tmp/workers.log")" -ge 2 ] && break; sleep 0.5; done
[ "$(grep -c 'Registered to' "$tmp/workers.log")" -ge 2 ] || { cat "$tmp/workers.log" >&2; fail "the Dask workers did not start"; }
address=$("$py" -c "import json, sys; print(json.load(open(sys.argv[1]))['address'])" "$tmp/scheduler.json")

quick=(--quick --data "$euroc" --timing-run none --quiet)
"$root/scripts/experiment" "${quick[@]}" --scheduler "$address" --out "$tmp/dask" >"$tmp/dask.log" 2>&1 \
  || { cat "$tmp/dask.log" >&2; fail "scripts/experiment --scheduler $address"; }
"$root/scripts/experiment" "${quick[@]}" --workers 2 --out "$tmp/local" >"$tmp/local.log" 2>&1 \
  || { cat "$tmp/local.log" >&2; fail "scripts/experiment --workers 2"; }
"$py" - "$tmp/dask/results.json" "$tmp/local/results.json" "$tmp/dask/summary.csv" "$tmp/local/summary.csv" <<'PY'
import json, sys
d, l = (json.load(open(p)) for p in sys.argv[1:3])
strip = lambda doc: [{k: v for k, v in r.items() if k not in ("wall_s", "timing", "refine_ms")} for r in doc["records"]]
assert d["scheduler"] and d["cells_cached"] == 0 and d["num_runs"] == 4, (d["scheduler"], d["cells_cached"])
assert strip(d) == strip(l), "the records of the Dask run differ from the local run's"
# The table the report shows, from the same records: identical, timings aside.
ds, ls = (open(p).read().splitlines() for p in sys.argv[3:5])
head = ds[0].split(",")
keep = [i for i, k in enumerate(head) if not k.startswith("upd_")]
rows = lambda lines: [[line.split(",")[i] for i in keep] for line in lines]
assert rows(ds) == rows(ls), "summary.csv of the Dask run differs from the local run's"
print("dask and local runs agree: %d records" % len(d["records"]))
PY
echo "test_experiment_engine: ok"
