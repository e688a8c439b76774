"""Fixtures shared by the test modules."""
import shutil

import pytest


@pytest.fixture
def scene_copy(clip, tmp_path):
    """A writable copy of the module's ``clip`` scene (each tracking module renders its own
    ``clip``; a test that damages frames or the scene works on this copy)."""
    dst = tmp_path / "clip"
    shutil.copytree(clip, dst)
    return dst
