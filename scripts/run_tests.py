"""Run the test suite: ``python scripts/run_tests.py [pytest args]``.

pytest exits 5 when it collects no test; a suite that ran nothing has not passed, so that is
turned into a failure with a message instead of a silent green run. The ``__main__`` guard
matters: process pools that spawn (Prefect's) re-import the main module in each worker.

The suite runs on two pytest-xdist workers, one test file at a time per worker
(``--dist loadfile``: a module's fixtures, such as the tutorial's commands or the flow's runs,
run once); ``tests/conftest.py`` puts the slowest files first so that they do not end the run
alone. Most of its time is spent waiting on SUMO, Prefect and subprocesses, so two workers
on two cores halve the wall time (11 min -> 7 min here). Pass ``-n 0`` (or your own ``-n``) to
change that.
"""

import os
import sys

import pytest


def main(argv: list[str]) -> int:
    if not any(a == "-n" or a.startswith(("-n", "--numprocesses")) for a in argv):
        workers = str(min(2, os.cpu_count() or 1))
        argv = ["-n", workers, "--dist", "loadfile", *argv]
    code = pytest.main(argv)
    if code == pytest.ExitCode.NO_TESTS_COLLECTED:
        print("run_tests: pytest collected no tests; failing on purpose", file=sys.stderr)
        return 1
    return int(code)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
