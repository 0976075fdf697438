"""trackwear: models."""

import os as _os

# One OpenBLAS thread per process, unless the caller chose otherwise (Dask's nanny sets the same
# for its workers). trackwear parallelises over processes (a route's simulations run on a pool of
# workers) and its linear algebra is on matrices of a few tens of rows (the train's constraint
# projection), too small for BLAS threads to help. OpenBLAS's threads, woken by one such call,
# busy-wait for the next: ``bench/train.py`` used 174-183 % CPU with two threads, 101 % with one,
# at the same wall time within this machine's noise. The variable is read when numpy loads
# its BLAS, so this runs before numpy is imported; ``pipeline`` and ``flows`` import this package
# first for that reason.
_os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from models._numba_cache import ensure_fresh as _ensure_fresh  # noqa: E402

# numba's cache tracks only the file that defines a kernel; the kernels inline control.py
_ensure_fresh()
