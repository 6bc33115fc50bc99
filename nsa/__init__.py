"""nsa: a MuJoCo benchmark suite for null-space-avoidance control of underactuated robots.

Importing the package imports no MuJoCo: `nsa.control` is numpy and numba. The modules that
simulate import MuJoCo through `nsa.core.gl.import_mujoco`, so that a MUJOCO_GL that cannot load
never stops a sweep, which needs no OpenGL.
"""

__version__ = "0.1.0"
