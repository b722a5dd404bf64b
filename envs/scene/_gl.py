"""Headless OpenGL: select OSMesa before MuJoCo is imported, unless the user chose."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault(
    "PYOPENGL_PLATFORM",
    os.environ["MUJOCO_GL"] if os.environ["MUJOCO_GL"] in ("osmesa", "egl") else "osmesa",
)
