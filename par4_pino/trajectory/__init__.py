"""Trajectories: the paper's pick-and-place cycle (Figs 4–5)."""

from .pick_and_place import MAX_SAMPLES, PickAndPlaceSpec, Trajectory, poly4567

__all__ = ["MAX_SAMPLES", "PickAndPlaceSpec", "Trajectory", "poly4567"]
