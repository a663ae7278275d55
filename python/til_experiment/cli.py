"""The command line of the experiment engine: `python -m til_experiment SUITE [options]` (scripts/experiment
--suite SUITE, and the wrappers scripts/compare_baselines, scripts/bench_vs_gtsam, scripts/fault_suite).

Every suite takes the engine's options: --workers N (cells at a time on this machine; default the logical CPUs),
--scheduler ADDRESS (run the cells on an existing Dask distributed cluster instead; its workers must see this
checkout's build and data at the same paths), --no-cache (run every cell again even if its cached result is valid).
Exit codes: 0 done, 1 error, 2 usage error, 3 some runs failed (the outputs are still written).
"""
import argparse
import os
import shlex
import sys

from . import paper, paper_plots, paper_report
from .common import ROOT, ExperimentError, UsageError

SUITES = {}  # name -> (module, help); a module has add_arguments(parser) and run(args, engine_options, command)


def _register():
    from . import baselines, faults, gtsam_suites, real, robust
    SUITES.update({
        "paper": (paper, "the paper's sweep: scenarios x BS counts x TOA modes x seeds on EuRoC V1_01"),
        "real": (real, "the real UWB flights (UTIL) x estimators x bias handling"),
        "robust": (robust, "NLOS scenarios x robust kernels x estimators (EuRoC)"),
        "outliers": (baselines.Outliers, "outlier protection settings x range sources, clean and faulted"),
        "gaussian": (baselines.Gaussian, "BS counts x Gaussian range sigmas (graph, optionally GTSAM)"),
        "tune": (baselines.Tune, "noise-parameter grids of the baselines (synthetic flight)"),
        "compare": (baselines.Compare, "every estimator on the paper's configurations"),
        "gtsam": (gtsam_suites.Gtsam, "GTSAM iSAM2 on made problems"),
        "bench-gtsam": (gtsam_suites.Bench, "our smoother against GTSAM iSAM2 on one problem"),
        "faults": (faults, "the estimator under injected faults, offline and through the ROS nodes"),
    })


def parser():
    _register()
    raw = argparse.RawDescriptionHelpFormatter
    ap = argparse.ArgumentParser(prog="scripts/experiment", description=__doc__, formatter_class=raw)
    sub = ap.add_subparsers(dest="suite", metavar="SUITE")
    sub.required = True
    for name, (mod, help_) in SUITES.items():
        p = sub.add_parser(name, help=help_, description=(mod.__doc__ or help_).strip(), formatter_class=raw)
        mod.add_arguments(p)
        g = p.add_argument_group("engine")
        g.add_argument("--workers", "--threads", type=int, default=None, dest="workers",
                       help="cells at a time on this machine [the logical CPUs]")
        g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="run the cells on this Dask distributed scheduler (e.g. tcp://host:8786)")
        g.add_argument("--no-cache", action="store_true", help="run every cell again")
        g.add_argument("--report-command", default=None, help="the command line to quote in the report")
    p = sub.add_parser("report", help="a paper results folder's report.md and summaries, again",
                       description=paper_report.__doc__, formatter_class=raw)
    p.add_argument("results_dir")
    p.add_argument("--command", default="", help="the command line to quote in the report")
    p = sub.add_parser("publish", help="a paper results folder into docs/results/paper_v1_01.md and docs/images",
                       description="Replace the generated block of the results page with a paper results folder's "
                       "tables and copy its figures into the images folder; the page's analysis is left as it is.",
                       formatter_class=raw)
    p.add_argument("results_dir")
    p.add_argument("--page", default=os.path.join(ROOT, "docs", "results", "paper_v1_01.md"))
    p.add_argument("--images", default=os.path.join(ROOT, "docs", "images"))
    p.add_argument("--detail-page", default=os.path.join(ROOT, "docs", "experiment.md"),
                   help="the page that gets the report's per-axis tables and timings ('' for none)")
    p = sub.add_parser("plots", help="a paper results folder's figures, again", description=paper_plots.__doc__,
                       formatter_class=raw)
    p.add_argument("results_dir")
    p.add_argument("--traj", default="mmmagic_indoor_los", help="scenario of the trajectory figure")
    return ap


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    ap = parser()
    a = ap.parse_args(argv)
    try:
        if a.suite == "report":
            paper_report.write_report(a.results_dir, a.command)
            return 0
        if a.suite == "publish":
            paper_report.publish(a.results_dir, a.page, a.images, a.detail_page or None)
            return 0
        if a.suite == "plots":
            paper_plots.write_figures(a.results_dir, a.traj)
            return 0
        if a.workers is not None and a.workers < 1:
            raise UsageError("--workers expects a positive count")
        eng = {"workers": a.workers, "scheduler": a.scheduler, "use_cache": not a.no_cache}
        command = a.report_command or "scripts/experiment --suite " + " ".join(shlex.quote(x) for x in argv)
        return SUITES[a.suite][0].run(a, eng, command) or 0
    except UsageError as e:
        print("experiment %s: %s" % (a.suite, e), file=sys.stderr)
        return 2
    except ExperimentError as e:
        print("experiment %s: error: %s" % (a.suite, e), file=sys.stderr)
        return 1
