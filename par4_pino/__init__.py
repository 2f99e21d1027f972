"""par4_pino: modelling and control of a four-limb Schönflies-motion parallel robot."""

__version__ = "0.1.0"
