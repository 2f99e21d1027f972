"""Trajectories: the paper's pick-and-place cycle (Figs 4–5)."""

from .pick_and_place import PickAndPlaceSpec, Trajectory, poly4567

__all__ = ["PickAndPlaceSpec", "Trajectory", "poly4567"]
