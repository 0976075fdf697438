"""pipeline.memory.trim: freed heap pages go back to the system; the flow's worker tasks trim."""

import subprocess
import sys
import textwrap

import pytest

from pipeline import memory

glibc = pytest.mark.skipif(memory._malloc_trim() is None, reason="no glibc malloc_trim here")


@glibc
def test_trim_returns_the_pages_of_a_fragmented_heap():
    # 2 000 blocks of 100 kB (below glibc's mmap threshold: they come from the heap), each
    # followed by a small block that stays: freeing the big ones leaves holes that glibc keeps
    code = textwrap.dedent("""
        import json
        from pipeline import memory

        def rss():
            with open("/proc/self/statm") as f:
                return int(f.read().split()[1]) * 4096

        base = rss()
        big, keep = [], []
        for _ in range(2000):
            big.append(bytearray(100_000))
            keep.append(bytearray(100))
        held = rss()
        del big
        freed = rss()
        ran = memory.trim()
        print(json.dumps(dict(base=base, held=held, freed=freed, trimmed=rss(), ran=ran)))
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    import json

    m = json.loads(out)
    allocated = m["held"] - m["base"]
    assert m["ran"] is True
    assert allocated > 150e6
    # what was freed is back with the system: within a fifth of the allocation of the start
    assert m["trimmed"] - m["base"] < 0.2 * allocated, m


def test_trim_keeps_live_objects():
    import numpy as np

    a = np.arange(1_000_000, dtype=float)
    expected = a.sum()
    memory.trim()
    assert a.sum() == expected


def test_worker_tasks_trim_when_done():
    from flows import assess_flow

    for t in (assess_flow.simulate_traffic, assess_flow.simulate_vehicle,
              assess_flow.compute_damage):
        assert assess_flow._trim_worker in t.on_completion_hooks, t.name
        assert assess_flow._trim_worker in t.on_failure_hooks, t.name
