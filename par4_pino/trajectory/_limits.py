"""The size limit every trajectory shares."""

#: Most samples a cycle may have: every trajectory, feedforward and simulation is bounded by
#: it (1e6 samples is 100 s at the default 1e-4 s, and ~1 GB of arrays for a simulation).
MAX_SAMPLES = 1_000_000
