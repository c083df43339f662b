"""bodyimage: toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulders)."""

import os

# Offscreen rendering without a screen: MuJoCo reads MUJOCO_GL when it is first imported, so the
# default is set here, before any bodyimage module imports mujoco. Set MUJOCO_GL yourself (glfw,
# osmesa) to choose another backend.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
