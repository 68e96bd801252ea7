"""Landmarks, heading-corrected odometry and the topo-geometric map."""
