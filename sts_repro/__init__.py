"""sts_repro: a reproducible sit-to-stand exoskeleton control pipeline (MuJoCo, TorchRL)."""

import os

# dm_control picks its OpenGL backend at import; off-screen rendering works here with EGL
# (Mesa on the CPU). A user's own MUJOCO_GL wins.
os.environ.setdefault("MUJOCO_GL", "egl")
