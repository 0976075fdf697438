"""Run the test suite: ``python scripts/run_tests.py [pytest args]``.

pytest exits 5 when it collects no test; a suite that ran nothing has not passed, so that is
turned into a failure with a message instead of a silent green run. The ``__main__`` guard
matters: process pools that spawn (Prefect's) re-import the main module in each worker.
"""

import sys

import pytest


def main(argv: list[str]) -> int:
    code = pytest.main(argv)
    if code == pytest.ExitCode.NO_TESTS_COLLECTED:
        print("run_tests: pytest collected no tests; failing on purpose", file=sys.stderr)
        return 1
    return int(code)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
