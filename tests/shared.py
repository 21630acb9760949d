"""Where the tests find the benchmark data (the Freiburg logs and bags, the ROS 1 demo bag).

``COOPSLAM_DATA`` names the folder when set; otherwise it is ``shared/data`` in the nearest folder
above the repository that has one (``../shared/data`` beside a clone, or beside a folder of
worktrees). Tests that need it skip, with the path in the reason, when the file is not there.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

__all__ = ["DATA", "needs_data"]

ENV = "COOPSLAM_DATA"
_ROOT = Path(__file__).resolve().parents[1]


def data_dir() -> Path:
    if os.environ.get(ENV):
        return Path(os.environ[ENV]).expanduser()
    return next((p / "shared" / "data" for p in _ROOT.parents if (p / "shared" / "data").is_dir()),
                _ROOT.parent / "shared" / "data")


DATA = data_dir()


def needs_data(*relative: str):
    """Skip unless every ``relative`` path exists under :data:`DATA` (the reason names the first missing)."""
    missing = [DATA / r for r in relative if not (DATA / r).exists()]
    return pytest.mark.skipif(bool(missing), reason=f"{missing[0] if missing else DATA} not present "
                                                    f"(set {ENV} to the data folder)")
