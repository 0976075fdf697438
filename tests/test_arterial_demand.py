"""The arterial background model (pipeline.demand.od_table): its directional flow is about
``vehicles_per_hour`` on every section of a corridor, whatever the corridor's length.

A gravity model (destinations drawn by the origins' weights, what od_table did before) loads
the middle of a long corridor with the cross streets' traffic: 1.7 x ``vehicles_per_hour`` at
the middle of an 18 km corridor with 22 junctions, beyond its signals' capacity."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pipeline.config import load_route
from pipeline.demand import od_table
from pipeline.sumo_network import build_network
from tests.synthetic import generator

REPO = Path(__file__).resolve().parents[1]


def _section_flows(folder, cache):
    cfg = load_route(folder).sumo
    od = od_table(cfg, build_network(cfg, cache))
    eastbound = np.array([sum(r for r, p in od if e in p) for e in cfg.route_edges])
    return od, eastbound


@pytest.fixture(scope="module")
def long_corridor(tmp_path_factory):
    gen = generator()
    spec = gen.RouteSpec(14.0, day_types=1, bands=1, seed=3)
    return gen.generate(tmp_path_factory.mktemp("corridor") / "r", spec)


@pytest.mark.parametrize("which", ["demo", "long"])
def test_directional_flow_is_the_demand_on_every_section(which, long_corridor, tmp_path):
    folder = REPO / "data" / "routes" / "demo" if which == "demo" else long_corridor
    od, eastbound = _section_flows(folder, tmp_path)
    assert eastbound[0] == pytest.approx(1.0, abs=1e-9)   # the west end emits 1 x vph
    assert np.all(np.abs(eastbound - 1.0) < 0.06), eastbound
    if which == "long":
        assert len(eastbound) > 15


def test_rates_are_the_fringe_weights(long_corridor, tmp_path):
    """Each fringe node emits its weight (ends 1, cross streets cross_street_share) x vph, and
    every path starts and ends on the network's fringe."""
    cfg = load_route(long_corridor).sumo
    od, _ = _section_flows(long_corridor, tmp_path)
    n_cross = len({p[0] for _, p in od}) - 2
    total = sum(r for r, _ in od)
    assert total == pytest.approx(2.0 + cfg.cross_street_share * n_cross, rel=1e-9)
    assert all(r > 0 for r, _ in od)


def test_background_routes_do_not_depend_on_thread_timing(tmp_path):
    """Two threads computing the demo's table on one shared net get the table one thread gets.

    sumolib's routing cache (a distance table per origin edge, written during every search)
    made the paths depend on how the threads interleaved: with the interpreter switching
    threads every microsecond, 13 of 30 such pairs differed. Here both caches of the table
    (the net, the table itself) are cleared before each pair so that every pair computes."""
    import sys
    import threading

    from pipeline import demand, sumo_network

    cfg = load_route(REPO / "data" / "routes" / "demo").sumo
    net = build_network(cfg, tmp_path)
    reference = od_table(cfg, net)
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-6)
    try:
        for _ in range(10):
            sumo_network.read_net.cache_clear()
            demand._od_table.cache_clear()
            sumo_network.read_net(str(net))         # one net, shared by the two threads
            out: list = [None, None]

            def compute(i, out=out):
                out[i] = od_table(cfg, net)

            threads = [threading.Thread(target=compute, args=(i,)) for i in range(2)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
            assert out[0] == reference and out[1] == reference
    finally:
        sys.setswitchinterval(interval)


def test_the_table_is_recomputed_when_the_network_file_changes(tmp_path):
    import os
    import shutil

    cfg = load_route(REPO / "data" / "routes" / "demo").sumo
    net = tmp_path / "copy.net.xml"
    shutil.copy(build_network(cfg, tmp_path), net)
    first = od_table(cfg, net)
    assert od_table(cfg, net) is first          # cached per process
    os.utime(net, ns=(1, 1))                      # same bytes, another modification time
    again = od_table(cfg, net)
    assert again is not first and again == first
