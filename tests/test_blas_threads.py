"""trackwear's processes run OpenBLAS on one thread unless the caller chose otherwise (issue 15;
see models/__init__.py)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

PROBE = """
import ctypes, glob, os, sys
import {module}
import numpy as np
libs = glob.glob(os.path.join(os.path.dirname(np.__file__) + ".libs", "libscipy_openblas*.so"))
if not libs:
    print("no-openblas")
    sys.exit(0)
lib = ctypes.CDLL(libs[0])
get = getattr(lib, "scipy_openblas_get_num_threads64_", None) or lib.scipy_openblas_get_num_threads
print(get())
"""


def _threads(module: str, env_value: str | None) -> str:
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if env_value is not None:
        env["OPENBLAS_NUM_THREADS"] = env_value
    out = subprocess.run([sys.executable, "-c", PROBE.format(module=module)], env=env,
                         capture_output=True, text=True, timeout=120, check=True)
    value = out.stdout.strip().splitlines()[-1]
    if value == "no-openblas":
        pytest.skip("numpy is not linked to the scipy-openblas wheel library here")
    return value


@pytest.mark.parametrize("module", ["models.train", "pipeline.assess", "flows.cli"])
def test_one_blas_thread_after_importing_any_package(module):
    # OpenBLAS's own default is one thread per core
    assert _threads(module, None) == "1"


def test_the_callers_thread_count_wins():
    assert _threads("pipeline.assess", "2") == "2"
