"""Trajectories: the paper's pick-and-place cycle (Figs 4–5), any sampled trajectory, its CSV
files, and longer references made of it (repeated cycles, dwells, a hold)."""

from .pick_and_place import MAX_SAMPLES, PickAndPlaceSpec, Trajectory, poly4567

__all__ = ["MAX_SAMPLES", "PickAndPlaceSpec", "Trajectory", "poly4567"]
