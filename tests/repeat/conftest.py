"""A short taught route in the simulator, shared by the repeat tests (taught once per session)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def straight_route(tmp_path_factory):
    """The reactive navigator's first 12 s of 'straight' (about 4.5 m) as a route folder."""
    from lowres_nav.sim.runner import run_sim

    base = tmp_path_factory.mktemp("teach")
    route = base / "route"
    s = run_sim("straight", base / "run", seed=0, seconds=12.0, plot=False, mapping=False,
                teach=route)
    assert s["teach"]["keyframes"] > 30 and s["collisions"] == 0
    return route


@pytest.fixture(scope="session")
def straight_route_ideal(tmp_path_factory):
    """The same first 12 s of 'straight' taught through the ideal camera."""
    from lowres_nav.sim.runner import run_sim

    base = tmp_path_factory.mktemp("teach-ideal")
    route = base / "route"
    s = run_sim("straight", base / "run", seed=0, seconds=12.0, plot=False, mapping=False,
                teach=route, camera="ideal")
    assert s["teach"]["keyframes"] > 30 and s["collisions"] == 0
    return route
