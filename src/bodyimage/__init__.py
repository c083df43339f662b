"""bodyimage: toolkit and simulator for musculoskeletal humanoids (Kengoro-like shoulders).

Rendering uses MuJoCo's GL backend, chosen by ``MUJOCO_GL`` when mujoco is first imported: on a
Linux machine without a display set ``MUJOCO_GL=egl`` first (the ``bodyimage`` command does).
"""

__version__ = "0.1.0"
