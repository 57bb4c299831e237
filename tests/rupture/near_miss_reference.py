"""imbalanced-learn's NearMiss on sets the C++ test writes: prints sample_indices_, one line
per input file (one process for all: importing scikit-learn takes a second or two).

Each input file: a first line "version n_neighbors n_neighbors_ver3", then one sample per line,
"label x1 x2 ...". Run with Debian's /usr/bin/python3 (python3-imblearn, tests only).
"""
import sys
import warnings

import numpy as np
from imblearn.under_sampling import NearMiss


def select(path):
    with open(path) as f:
        version, k, k3 = (int(v) for v in f.readline().split())
        rows = [line.split() for line in f if line.strip()]
    y = np.array([int(r[0]) for r in rows])
    x = np.array([[float(v) for v in r[1:]] for r in rows])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # version 3's "not enough samples" is part of what is compared
        sampler = NearMiss(version=version, n_neighbors=k, n_neighbors_ver3=k3)
        sampler.fit_resample(x, y)
    return " ".join(str(i) for i in sampler.sample_indices_)


if __name__ == "__main__":
    for path in sys.argv[1:]:
        print(select(path))
