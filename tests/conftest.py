"""Shared fixtures. Real data lives beside the project in ../shared/data (never copied in)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# the suite never reads or fills a user's caches (~/.cache/msq-hsi): one fresh folder per run
os.environ["MSQ_HSI_CACHE"] = tempfile.mkdtemp(prefix="msq-hsi-test-cache-")

SHARED_CMU = Path(__file__).resolve().parents[1].parent / "shared/data/cmu"


@pytest.fixture(scope="session")
def cmu_dir() -> Path:
    """Folder of the real CMU takes (../shared/data/cmu); skips the test when it is absent."""
    if not SHARED_CMU.is_dir():
        pytest.skip("../shared/data/cmu is absent: real CMU takes are needed for this test")
    return SHARED_CMU
