"""Test-session setup."""

import os

# MuJoCo chooses its OpenGL backend when it is first imported, and several test modules import
# it: pick headless EGL before any of them does (the package does the same before its own
# first import), so that the rendering tests get real frames rather than the fallback drawing.
os.environ.setdefault("MUJOCO_GL", "egl")
