"""The synthetic route generator of bench/scale.py (``bench/_synthetic_route.py``), loaded
once for the tests that generate routes with it."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def generator():
    name = "trackwear_bench_synthetic_route"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, REPO / "bench" / "_synthetic_route.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
