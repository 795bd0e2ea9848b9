"""Test-session settings: the horizon-table disk cache lives in a temporary directory, never ~/.cache."""

from __future__ import annotations

import os
import tempfile

# Set at import (before any test builds a world), so worker processes inherit it too.
_CACHE = tempfile.mkdtemp(prefix="radarfly-test-cache-")
os.environ["RADARFLY_CACHE_DIR"] = _CACHE
