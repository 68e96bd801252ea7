"""Routes on path networks: the side-opening percept, the route follower beside the
navigator, ground-truth scoring of the branches taken (docs/networks.md)."""

from .follower import FollowerConfig, RouteFollower, RouteRecord, parse_route
from .percepts import floor_rows

__all__ = ["FollowerConfig", "RouteFollower", "RouteRecord", "floor_rows", "parse_route"]
