"""Shared fixtures. Tests that need the real sample motions skip when ../shared/data is absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"
SHARED_REFERENCE = REPO.parent / "shared" / "reference"


def shared_file(name: str) -> Path:
    path = SHARED_DATA / name
    if not path.is_file():
        pytest.skip(f"sample file {path} not present (outside the project's workplace)")
    return path


@pytest.fixture(scope="session")
def g1():
    from wmlabel.robots import get_profile

    return get_profile("g1_23dof")


@pytest.fixture(scope="session")
def g1_29():
    from wmlabel.robots import get_profile

    return get_profile("g1_29dof")


def standing_motion(profile, num_frames: int = 50, fps: float = 50.0, clip_id: str = "stand"):
    """The default standing pose held still, root at the default height."""
    from wmlabel.motion import RobotMotion

    T = num_frames
    return RobotMotion(
        clip_id=clip_id,
        fps=fps,
        robot=profile.name,
        joint_names=list(profile.joint_names),
        root_pos_m=np.tile([0.0, 0.0, profile.default_root_height_m], (T, 1)),
        root_quat_wxyz=np.tile([1.0, 0.0, 0.0, 0.0], (T, 1)),
        dof_pos_rad=np.tile(profile.default_pose_rad, (T, 1)),
        metadata={"source": {"file": None, "format": "synthetic"}},
    )


@pytest.fixture
def one_torch_thread():
    """Single-threaded torch for a test: on a shared 2-core machine an OpenMP team of 2 stalls (docs/wm.md)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
