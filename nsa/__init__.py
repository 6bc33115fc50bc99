"""nsa: a MuJoCo benchmark suite for null-space-avoidance control of underactuated robots."""

__version__ = "0.1.0"
