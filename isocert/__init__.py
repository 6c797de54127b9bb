"""isocert: ISO/TS 15066 certification and analysis for collaborative robot cells."""

__version__ = "0.1.0"
