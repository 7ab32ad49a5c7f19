"""The `apprentice` command, the paper reproductions and the benchmarks.

Importing this package (every `apprentice` command, `python -m experiments.bench`) runs BLAS
on one thread unless the environment already says otherwise: the learners' hot loops are
sparse solves and vector operations on 10^3-10^5 entries, where a multi-threaded OpenBLAS
only adds synchronisation, and its spinning threads compete with a sweep's worker
processes (one warm policy iteration on the 128x128 gridworld took 14.3 s with OpenBLAS's
threads on a loaded 2-core machine, 0.2 s with one). Worker processes inherit the setting.
"""

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")
