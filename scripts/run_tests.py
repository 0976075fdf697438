"""Run the test suite: ``python scripts/run_tests.py [pytest args]``.

pytest exits 5 when it collects no test; a suite that ran nothing has not passed, so that is
turned into a failure with a message instead of a silent green run.
"""

import sys

import pytest

code = pytest.main(sys.argv[1:])
if code == pytest.ExitCode.NO_TESTS_COLLECTED:
    print("run_tests: pytest collected no tests; failing on purpose", file=sys.stderr)
    code = 1
sys.exit(int(code))
