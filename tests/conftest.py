"""Shared test set-up. The shared helpers are plain functions in ``helpers.py``
(``from helpers import batch_ridge, without_timing``): test modules and the small helper
modules beside them (``robustness/helpers.py``) call them alike, which fixtures would not allow.
"""

from __future__ import annotations

import sys
from pathlib import Path

# pytest's default (prepend) import mode already puts this folder on sys.path for this file;
# say it here so that ``from helpers import ...`` works under any import mode.
_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
