"""Unit tests of the experiment engine's runner (python/til_experiment/engine.py) with shell commands as cells:
order of the results, exit codes, the cache (kept, invalidated by a changed command or input, never kept for a
failed cell), and, when dask.distributed is installed, the same results from a local cluster of two workers; the
progress line of a run without a figure.
Run: python3 test/python/test_engine.py (test/scripts/test_experiment_engine.sh)."""
import os
import shutil
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
from til_experiment.common import fmt  # noqa: E402
from til_experiment.engine import Cell, run_cells  # noqa: E402
from til_experiment.paper import progress_line  # noqa: E402


def counting_cell(tmp, name, text, counter, exit_code=0, dep=None):
    """A cell writing TEXT into OUT/out.txt and appending a line to COUNTER (how many times it really ran)."""
    out = os.path.join(tmp, name)
    script = 'echo "%s" > "$0/out.txt"; echo x >> "%s"; exit %d' % (text, counter, exit_code)
    return Cell(name, out, [["/bin/sh", "-c", script, out]], deps=[dep] if dep else [])


def runs(counter):
    return sum(1 for _ in open(counter)) if os.path.exists(counter) else 0


class EngineTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp()
        self.counter = os.path.join(self.tmp, "count")

    def tearDown(self):
        shutil.rmtree(self.tmp)

    def test_results_in_order_and_cached(self):
        cells = [counting_cell(self.tmp, "c%d" % i, "v%d" % i, self.counter) for i in range(5)]
        first = run_cells(cells, workers=3)
        self.assertEqual([r["name"] for r in first], ["c%d" % i for i in range(5)])
        self.assertTrue(all(r["exit"] == 0 and not r["cached"] for r in first))
        self.assertEqual(runs(self.counter), 5)
        self.assertEqual(open(os.path.join(cells[3].out, "out.txt")).read().strip(), "v3")
        again = run_cells(cells, workers=2)
        self.assertTrue(all(r["cached"] for r in again))
        self.assertEqual(runs(self.counter), 5)  # nothing ran again
        run_cells(cells, workers=2, use_cache=False)
        self.assertEqual(runs(self.counter), 10)

    def test_changed_command_or_input_runs_again(self):
        dep = os.path.join(self.tmp, "input.yaml")
        with open(dep, "w") as f:
            f.write("a: 1\n")
        run_cells([counting_cell(self.tmp, "c", "one", self.counter, dep=dep)], workers=1)
        run_cells([counting_cell(self.tmp, "c", "two", self.counter, dep=dep)], workers=1)  # another command
        self.assertEqual(runs(self.counter), 2)
        with open(dep, "w") as f:
            f.write("a: 22\n")  # another size: another input
        r = run_cells([counting_cell(self.tmp, "c", "two", self.counter, dep=dep)], workers=1)[0]
        self.assertFalse(r["cached"])
        self.assertEqual(runs(self.counter), 3)

    def test_failed_cell_is_reported_and_not_cached(self):
        cells = [counting_cell(self.tmp, "ok", "fine", self.counter),
                 counting_cell(self.tmp, "bad", "broken", self.counter, exit_code=4)]
        r = run_cells(cells, workers=2)
        self.assertEqual([x["exit"] for x in r], [0, 4])
        r = run_cells(cells, workers=2)
        self.assertEqual([x["cached"] for x in r], [True, False])
        self.assertEqual(runs(self.counter), 3)
        missing = Cell("missing", os.path.join(self.tmp, "m"), [["/no/such/tool"]])
        self.assertEqual(run_cells([missing])[0]["exit"], 127)

    def test_dask_cluster_gives_the_same_results(self):
        try:
            from dask.distributed import LocalCluster
        except ImportError:
            self.skipTest("dask.distributed is not installed (scripts/install_deps puts it into .venv)")
        cells = [counting_cell(self.tmp, "d%d" % i, "w%d" % i, self.counter) for i in range(4)]
        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
            r = run_cells(cells, scheduler=cluster.scheduler_address)
        self.assertEqual([x["name"] for x in r], ["d%d" % i for i in range(4)])
        self.assertTrue(all(x["exit"] == 0 and not x["cached"] for x in r))
        self.assertEqual([open(os.path.join(c.out, "out.txt")).read().strip() for c in cells],
                         ["w%d" % i for i in range(4)])
        self.assertTrue(all(x["cached"] for x in run_cells(cells, workers=1)))  # the cluster's cells are cached


class ProgressTest(unittest.TestCase):
    def test_a_diverged_or_missing_figure_does_not_stop_the_sweep(self):
        # A run whose online estimate is non-finite has no online ATE (null in its record): the progress line and
        # the reports print it as n/a instead of raising, so the sweep goes on and keeps what it computed.
        self.assertEqual([fmt(None), fmt(float("nan")), fmt(float("inf")), fmt(3.8e150, 4), fmt(0.12345, 4), fmt(7)],
                         ["n/a", "nan", "inf", "3.8e+150", "0.1235", "7"])
        r = {"ok": True, "scenario": "s", "mode": "paper", "num_bs": 2, "seed": 1, "wall_s": 1.0,
             "smoothed": {"ate_m": 3.8e150, "rpe_consecutive": {"trans_m": None, "rot_deg": 0.05}},
             "online": {"ate_m": None}}
        line = progress_line(1, 2, r, 3.0)
        self.assertIn("ATE 3.8e+150 m (online n/a), RPE n/a m 0.050 deg", line)


if __name__ == "__main__":
    unittest.main(verbosity=2)
