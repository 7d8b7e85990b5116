"""Test set-up shared by every test: importing bpy writes into HOME, so HOME and the
XDG folders point at a temporary folder before anything imports bpy."""

import os
import sys
import tempfile
from pathlib import Path

_home = tempfile.mkdtemp(prefix="automesh-test-home-")
for var, sub in (("HOME", ""), ("XDG_CONFIG_HOME", ".config"), ("XDG_DATA_HOME", ".local/share"), ("XDG_CACHE_HOME", ".cache")):
    os.environ[var] = os.path.join(_home, sub)

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

# Hypothesis draws the same examples on every run (a fixed seed per test, no example database), so that
# `make test` and CI are reproducible: a failure found once is found again, never only by luck.  Set
# HYPOTHESIS_PROFILE=explore to draw new random examples while working on a method.
from hypothesis import settings  # noqa: E402

settings.register_profile("reproducible", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "reproducible"))

