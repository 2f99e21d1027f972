"""The package version, in a leaf module (imported by the package face and by results)."""

__version__ = "0.1.0"
