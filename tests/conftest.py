import os
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("LOWRES_NAV_SHARED", REPO.parent / "shared"))
SHARED_DATA = SHARED / "data"

# Every DDS participant of the tests -- this process and every subprocess, which inherit
# the environment -- stays on the loopback interface: no multicast, peers 127.0.0.1 only.
# Set unconditionally, so a developer's own CYCLONEDDS_URI never takes a test onto a network.
os.environ["CYCLONEDDS_URI"] = f"file://{REPO / 'firmware_bridge' / 'cyclonedds-loopback.xml'}"
#: a DDS domain of this test session only, so concurrent test runs on one machine never meet
DDS_DOMAIN = 1 + os.getpid() % 200


@pytest.fixture
def dds_domain() -> int:
    return DDS_DOMAIN


@pytest.fixture(scope="session")
def short_route(tmp_path_factory):
    """The first 5 s of 'straight' (about 1.5 m) taught in the simulator: a route short
    enough to repeat in real time, taught once per test session (tests only read it)."""
    from lowres_nav.sim.runner import run_sim

    base = tmp_path_factory.mktemp("teach-short")
    route = base / "route"
    run_sim("straight", base / "run", seed=0, seconds=5.0, plot=False, mapping=False, teach=route)
    return route


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def shared_data_or_skip(name: str) -> Path:
    path = SHARED_DATA / name
    if not path.is_dir():
        pytest.skip(f"shared data folder {path} is absent (only CI and developers have ../shared)")
    return path
