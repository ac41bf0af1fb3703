"""Shared pytest fixtures."""
from pathlib import Path

import pytest


@pytest.fixture
def shared_data() -> Path:
    """The course data folder ../shared/data next to the repository; skips if missing."""
    path = Path(__file__).resolve().parents[1].parent / "shared" / "data"
    if not path.is_dir():
        pytest.skip("../shared/data not present")
    return path
