"""Shared fixtures: one real Prefect server per test session, started on 127.0.0.1."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

import models  # noqa: F401  (before numpy: one BLAS thread per test worker, models/__init__.py)

REPO = Path(__file__).resolve().parents[1]
DEMO = REPO / "data" / "routes" / "demo"
PEER_GTFS = REPO.parent / "shared" / "peer" / "transitfeed-gtfs"
"""transitfeed's public test feeds, beside the repository: the one place tests look for them."""


def pytest_configure(config):
    """Under CI (``CI=true``) a missing peer-feed folder fails the run instead of skipping the
    ~49 tests that read it."""
    if os.environ.get("CI") == "true" and not PEER_GTFS.is_dir():
        raise pytest.UsageError(
            f"CI=true but the peer GTFS feeds are missing: {PEER_GTFS} (expected beside the "
            f"repository as ../shared/peer/transitfeed-gtfs); provide them or unset CI")


SLOW_FIRST = ("test_tutorial", "test_flow", "test_readme", "test_report", "test_traffic",
              "test_onboard", "test_route_checks", "test_config")
"""The slowest modules, slowest first (about 150, 270, 80, 80, 60, 25, 35 and 40 s)."""


def pytest_collection_modifyitems(config, items):
    """Run the slowest modules first (a stable sort by module; tests keep their order inside a
    module). With ``--dist loadfile`` on two workers (``scripts/run_tests.py``) the longest
    files then start first instead of ending the run alone."""
    rank = {m: i for i, m in enumerate(SLOW_FIRST)}

    def key(item):
        module = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        return rank.get(module, len(rank))

    items.sort(key=key)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="session")
def prefect_server(tmp_path_factory):
    """A `prefect server start` on 127.0.0.1 for the whole session; yields its API URL.

    The temporary server a bare flow run starts cannot schedule, and starting one per test
    costs ~10 s, so every Prefect test shares this one (PREFECT_API_URL points at it).
    """
    home = tmp_path_factory.mktemp("prefect-home")
    port = _free_port()
    url = f"http://127.0.0.1:{port}/api"
    env = dict(os.environ, PREFECT_HOME=str(home), PREFECT_SERVER_ANALYTICS_ENABLED="false",
               PREFECT_SERVER_API_HOST="127.0.0.1")
    env.pop("PREFECT_API_URL", None)
    exe = Path(sys.executable).with_name("prefect")
    log = open(home / "server.log", "w")
    # its own process group: `prefect server start` runs uvicorn as a child, and teardown must
    # stop both (a terminated CLI alone can leave the server running)
    proc = subprocess.Popen([str(exe), "server", "start", "--host", "127.0.0.1", "--port",
                             str(port)], env=env, stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True)
    deadline = time.monotonic() + 180
    while True:
        try:
            with urllib.request.urlopen(url + "/health", timeout=2) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            _stop_group(proc)
            raise RuntimeError(f"prefect server did not start; see {home / 'server.log'}")
        time.sleep(0.5)
    saved = {k: os.environ.get(k) for k in ("PREFECT_API_URL", "PREFECT_HOME",
                                             "PREFECT_SERVER_ANALYTICS_ENABLED")}
    os.environ.update(PREFECT_API_URL=url, PREFECT_HOME=str(home),
                      PREFECT_SERVER_ANALYTICS_ENABLED="false")
    from prefect.context import refresh_global_settings_context
    from prefect.settings import PREFECT_API_URL, PREFECT_HOME, temporary_settings

    # threads without the settings context read the global settings, made at import: they
    # get the URL too (else Prefect's events worker may start a temporary server of its own)
    refresh_global_settings_context()
    with temporary_settings(updates={PREFECT_API_URL: url, PREFECT_HOME: str(home)}):
        yield url
    for k, v in saved.items():
        if v is None:
            os.environ.pop(k, None)
        else:
            os.environ[k] = v
    refresh_global_settings_context()
    _stop_group(proc)
    log.close()


def _stop_group(proc: subprocess.Popen) -> None:
    """SIGTERM the process group of ``proc`` (the CLI and its uvicorn server); SIGKILL what is
    left of it after 20 s."""
    import signal

    def alive() -> bool:
        try:
            os.killpg(proc.pid, 0)
            return True
        except ProcessLookupError:
            return False

    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + 20
    while time.monotonic() < deadline:
        proc.poll()  # reap the CLI, so that only live members count
        if not alive():
            return
        time.sleep(0.2)
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    proc.wait()
