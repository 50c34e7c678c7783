import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

#: Real recordings shared beside the checkout (read-only); tests using them skip when absent.
SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


@pytest.fixture
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.skip(f"shared data not found at {SHARED_DATA}")
    return SHARED_DATA
