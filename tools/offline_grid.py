#!/usr/bin/env python3
"""The BS-count x Gaussian-sigma grid of the README: `tools/sweep.py gaussian` under its old name.

Usage: tools/offline_grid.py --out DIR [--data DIR] [--num-bs 2 3 4 5] [--sigma 0.70 0.35 0.18] [--seed 1] [--gtsam]
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sweep  # noqa: E402

if __name__ == "__main__":
    sys.exit(sweep.main(["gaussian"] + sys.argv[1:]))
