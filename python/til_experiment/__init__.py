"""The project's experiment engine: every suite (paper, real, robust, outliers, gaussian, tune, compare, gtsam,
bench-gtsam, faults) is a grid of cells (engine.py) run on a local pool or a Dask cluster, cached by their inputs,
then reported. `scripts/experiment --suite NAME --help`; docs/experiment.md."""
