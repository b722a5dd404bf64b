"""The MuJoCo scene of forceplan: pictures of plans and a physics check of stability.

Importing this package selects headless OpenGL (``MUJOCO_GL=osmesa``,
``PYOPENGL_PLATFORM=osmesa``) unless those variables are already set, before
MuJoCo is imported. Submodules: :mod:`forceplan.envs.scene.model` (the scene),
:mod:`forceplan.envs.scene.render` (pictures), :mod:`forceplan.envs.scene.sim` (stability in
simulation), :mod:`forceplan.envs.scene.agreement` (LP vs simulation), :mod:`forceplan.envs.scene.cli`.
"""

from __future__ import annotations

from forceplan.envs.scene import _gl  # noqa: F401
