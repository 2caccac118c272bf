"""Settings of every property-based test (hypothesis) in tests/ and ros2_ws/src/*/test/.

Derandomised (the examples follow from each test's source, so every run repeats the same
ones), with no example database and no per-example deadline (timings belong in
benchmarks); ``max_examples`` keeps the property tests of the whole suite to seconds on two
cores. Hypothesis also caches the constants it finds in the code under test: that cache
goes to the temporary directory, not into the tree (where pytest, whose ``norecursedirs``
the project sets, would warn about a ``.hypothesis`` directory at every run).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

set_hypothesis_home_dir(Path(tempfile.gettempdir()) / "l2f-hypothesis")
settings.register_profile(
    "l2f", derandomize=True, database=None, deadline=None, max_examples=40, print_blob=False
)
settings.load_profile("l2f")
