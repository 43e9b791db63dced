"""The fault-tolerant flight companion: planning, control, FDD and re-planning."""

__version__ = "0.1.0"
