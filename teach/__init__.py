"""teach — program a robot by demonstration: IMU hand trajectory corrected by vision."""

__version__ = "0.1.0"
