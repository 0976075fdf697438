"""trackwear: pipeline."""

import models  # noqa: F401  (first: one BLAS thread a process, see models/__init__.py)
