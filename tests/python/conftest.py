import os
import pathlib

import numpy as np
import pytest


def _data_dir():
    env = os.environ.get("MVG_DATA_DIR")
    if env:
        return pathlib.Path(env)
    return pathlib.Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


@pytest.fixture
def data_dir():
    d = _data_dir()
    if not (d / "house").is_dir():
        if os.environ.get("CI") == "true":
            pytest.fail(f"datasets not found at {d} (CI=true: a missing dataset is a failure)")
        pytest.skip(f"datasets not found at {d} (set MVG_DATA_DIR)")
    return d


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_cameras(rng, m):
    cams = []
    while len(cams) < m:
        p = rng.uniform(-1, 1, (3, 4))
        p[2, 3] += 3.0
        if abs(np.linalg.det(p[:, :3])) > 0.05:
            cams.append(p)
    return cams
