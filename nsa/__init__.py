"""nsa: a MuJoCo benchmark suite for null-space-avoidance control of underactuated robots."""

from nsa.gl import import_mujoco

# First, before any module imports mujoco: a MUJOCO_GL that cannot load must not stop a
# sweep, which never renders (see nsa.gl).
import_mujoco()

__version__ = "0.1.0"
