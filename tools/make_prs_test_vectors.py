#!/usr/bin/env python3
"""Generate the Gold-sequence test vectors in test/data/gold_py3gpp.txt with the independent PyPI package py3gpp
(nrPRBS). Run once, offline, in a throw-away virtual environment:
    python3 -m venv /tmp/venv-py3gpp && /tmp/venv-py3gpp/bin/pip install py3gpp
    /tmp/venv-py3gpp/bin/python tools/make_prs_test_vectors.py > test/data/gold_py3gpp.txt
c_init values are computed here from TS 38.211 §7.4.1.7.2 so that the C++ prsCinit is checked too."""
import numpy as np
from py3gpp import nrPRBS


def prs_cinit(n_id, n_slot, l, n_symb_slot=14):
    return (2**22 * (n_id // 1024) + 2**10 * (n_symb_slot * n_slot + l + 1) * (2 * (n_id % 1024) + 1)
            + (n_id % 1024)) % 2**31


print("# n_id n_slot l c_init n bits (c(0..n-1) of TS 38.211 5.2.1 from py3gpp.nrPRBS); see tools/make_prs_test_vectors.py")
for n_id, n_slot, l in [(123, 3, 5), (0, 0, 0), (1, 0, 2), (4095, 79, 13), (2048, 10, 7)]:
    c_init = prs_cinit(n_id, n_slot, l)
    n = 200
    bits = np.asarray(nrPRBS(c_init, n)).astype(int).ravel()
    print(n_id, n_slot, l, c_init, n, "".join(str(b) for b in bits))
