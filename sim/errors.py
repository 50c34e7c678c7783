"""Errors of the simulation layer."""

from algorithms.errors import TestbedError, ValidationError


class SceneError(TestbedError):
    """A scene could not be built, compiled or queried (a name not found, a bad parameter)."""


class RenderBackendError(TestbedError):
    """No usable OpenGL backend for headless rendering."""


__all__ = ["RenderBackendError", "SceneError", "ValidationError"]
