"""MuJoCo worlds and sensor models that emit :mod:`algorithms.types` records plus ground truth.

Importing this package selects headless EGL rendering (``MUJOCO_GL=egl``) unless the caller has
already chosen a backend; it must happen before :mod:`mujoco` is first imported, which is why the
variable is set here and why the rest of the repository imports MuJoCo only through ``sim``.
"""

import os as _os

_os.environ.setdefault("MUJOCO_GL", "egl")
if _os.environ["MUJOCO_GL"].lower() == "egl":
    _os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
elif _os.environ["MUJOCO_GL"].lower() == "osmesa":
    _os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")


def _register_envs() -> None:
    """Register ``testbed/Pursuit-v0`` (bump the version here when its behaviour changes)."""
    try:
        from gymnasium.envs.registration import register, registry
    except ImportError:  # gymnasium is a dependency; keep sim importable without it anyway
        return
    if "testbed/Pursuit-v0" not in registry:
        register(id="testbed/Pursuit-v0", entry_point="sim.pursuit_env:PursuitEnv",
                 max_episode_steps=600)


_register_envs()
