"""The suite's MuJoCo task families and the external adapter (found through entry points)."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
