"""Headless rendering of RGB, metric depth and semantic labels from a :class:`~sim.scene.Scene`.

Two OpenGL passes per frame: a normal pass read back as RGB, and a segmentation pass (flat id
colours, no lighting) read back as geom ids *and* depth. MuJoCo renders with a reversed-Z float
depth buffer; depth is converted to metres along the optical axis exactly as
``mujoco.Renderer`` does, and set to 0 where nothing was hit or beyond the far plane.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from algorithms.types import CameraIntrinsics
from sim.errors import RenderBackendError, SceneError
from sim.scene import Scene

__all__ = ["RenderOptions", "RenderedFrame", "Renderer"]


@dataclass(frozen=True, kw_only=True)
class RenderOptions:
    """Rendering effects. Shadows and reflections cost much on Mesa's software renderer.

    Attributes
    ----------
    shadows : bool
        Shadow mapping for lights that cast shadows.
    reflections : bool
        Planar reflections on reflective materials.
    skybox : bool
        Draw the skybox texture, when the model has one.
    """

    shadows: bool = False
    reflections: bool = False
    skybox: bool = True


@dataclass(frozen=True, eq=False)
class RenderedFrame:
    """One rendered view.

    Attributes
    ----------
    rgb : (H, W, 3) uint8 ndarray
    depth_m : (H, W) float32 ndarray
        Depth along the optical axis, metres; 0 where nothing was hit.
    labels : (H, W) int32 ndarray
        Semantic label id per pixel (0 = nothing hit); names in ``Scene.labels``.
    geom_ids : (H, W) int32 ndarray
        MuJoCo geom id per pixel, -1 where nothing (or a non-geom object) was hit.
    intrinsics : CameraIntrinsics
    """

    rgb: NDArray[np.uint8]
    depth_m: NDArray[np.float32]
    labels: NDArray[np.int32]
    geom_ids: NDArray[np.int32]
    intrinsics: CameraIntrinsics


def _gl_context_class() -> type:
    """The GLContext class of the backend named by ``MUJOCO_GL`` (default ``egl``).

    Chosen here rather than through ``mujoco.GLContext``, which is fixed when :mod:`mujoco` is
    first imported: a script that imports mujoco before ``sim`` would otherwise get GLFW, which
    needs a display.
    """
    backend = os.environ.get("MUJOCO_GL", "egl").lower().strip() or "egl"
    if backend == "egl":
        from mujoco.egl import GLContext
    elif backend == "osmesa":
        from mujoco.osmesa import GLContext
    elif backend in ("glfw", "glx"):
        from mujoco.glfw import GLContext
    else:
        raise RenderBackendError(f"MUJOCO_GL={backend!r} is not a backend the testbed can use; "
                                 "choose egl (default, headless), osmesa or glfw")
    return GLContext


def _make_context(width: int, height: int) -> mujoco.GLContext:
    try:
        ctx = _gl_context_class()(width, height)
        ctx.make_current()
    except RenderBackendError:
        raise
    except Exception as exc:  # noqa: BLE001 - backend errors come in many types
        raise RenderBackendError(
            f"cannot create an OpenGL context with MUJOCO_GL={os.environ.get('MUJOCO_GL')!r}: "
            f"{exc}. Headless rendering needs EGL (Debian: libegl1 libgl1-mesa-dri, and "
            "PyOpenGL >= 3.1.10) or OSMesa (MUJOCO_GL=osmesa, Debian: libosmesa6).") from exc
    return ctx


class Renderer:
    """Offscreen renderer for one scene at one image size.

    Parameters
    ----------
    scene : Scene
    width, height : int
        Image size; at most the scene's offscreen buffer size.
    options : RenderOptions

    Examples
    --------
    >>> with Renderer(scene, 320, 240) as r:          # doctest: +SKIP
    ...     frame = r.render("rgbd")
    """

    def __init__(self, scene: Scene, width: int, height: int,
                 options: RenderOptions | None = None) -> None:
        self.scene = scene
        self.width, self.height = int(width), int(height)
        self.options = options or RenderOptions()
        m = scene.model
        if self.width > m.vis.global_.offwidth or self.height > m.vis.global_.offheight:
            raise SceneError(
                f"image {self.width}x{self.height} exceeds the scene's offscreen buffer "
                f"{m.vis.global_.offwidth}x{m.vis.global_.offheight}; build the scene with a "
                "larger SceneBuilder(offscreen_size=...)")
        self._ctx = _make_context(self.width, self.height)
        self._mjr = mujoco.MjrContext(m, mujoco.mjtFontScale.mjFONTSCALE_100.value)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN.value, self._mjr)
        self._mjr.readDepthMap = mujoco.mjtDepthMap.mjDEPTH_ZEROFAR
        self._scn = mujoco.MjvScene(m, maxgeom=max(1000, 2 * m.ngeom + 100))
        self._opt = mujoco.MjvOption()
        self._cam = mujoco.MjvCamera()
        self._rect = mujoco.MjrRect(0, 0, self.width, self.height)
        self._rgb = np.empty((self.height, self.width, 3), np.uint8)
        self._depth = np.empty((self.height, self.width), np.float32)
        near = m.vis.map.znear * m.stat.extent
        far = m.vis.map.zfar * m.stat.extent
        zn, zf = np.float32(near), np.float32(far)
        c = -(zf + zn) / (zf - zn)
        d = -(np.float32(2) * zf * zn) / (zf - zn)
        self._c = np.float32(-0.5) * c - np.float32(0.5)
        self._d = np.float32(-0.5) * d
        self.far_m = float(far)
        self.near_m = float(near)

    # -- context management -------------------------------------------------------------------
    def close(self) -> None:
        """Free the GL resources (idempotent)."""
        if getattr(self, "_ctx", None) is not None:
            self._ctx.make_current()
            self._mjr.free()
            self._ctx.free()
            self._ctx = None

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:  # noqa: BLE001, S110 - best effort at interpreter exit
            pass

    # -- rendering ----------------------------------------------------------------------------
    def _update(self, camera: str, segment: bool,
                geomgroups: tuple[int, ...] | None = None) -> None:
        m, data = self.scene.model, self.scene.data
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = self.scene.camera_id(camera)
        groups = (0, 1, 2) if geomgroups is None else geomgroups
        for g in range(len(self._opt.geomgroup)):
            self._opt.geomgroup[g] = 1 if g in groups else 0
        mujoco.mjv_updateScene(m, data, self._opt, None, self._cam,
                               mujoco.mjtCatBit.mjCAT_ALL.value, self._scn)
        flags = self._scn.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = self.options.shadows and not segment
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = self.options.reflections and not segment
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = self.options.skybox and not segment
        flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = segment
        flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = segment

    def render_rgb(self, camera: str) -> NDArray[np.uint8]:
        """Colour image of a named camera, (H, W, 3) uint8."""
        self._ctx.make_current()
        self._update(camera, segment=False)
        mujoco.mjr_render(self._rect, self._scn, self._mjr)
        mujoco.mjr_readPixels(self._rgb, None, self._rect, self._mjr)
        return np.flipud(self._rgb).copy()

    def render_rgb_depth(self, camera: str) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """Colour and depth (metres, 0 = nothing) from one normal pass."""
        self._ctx.make_current()
        self._update(camera, segment=False)
        mujoco.mjr_render(self._rect, self._scn, self._mjr)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._mjr)
        return np.flipud(self._rgb).copy(), self._metric_depth(np.flipud(self._depth))

    def _metric_depth(self, raw: NDArray[np.float32]) -> NDArray[np.float32]:
        depth = (self._d / (raw.astype(np.float64) + self._c)).astype(np.float32)
        depth[(raw <= 0) | (depth >= np.float32(self.far_m * (1 - 1e-6)))] = 0.0
        return depth

    def render_depth_labels(self, camera: str, geomgroups: tuple[int, ...] | None = None
                            ) -> tuple[NDArray[np.float32], NDArray[np.int32], NDArray[np.int32]]:
        """Depth (metres, 0 = nothing), label ids and geom ids of a named camera.

        ``geomgroups`` restricts the pass to geoms of those groups (default 0, 1, 2: all visible
        geoms), e.g. to render a target alone and measure how much of it is occluded.
        """
        self._ctx.make_current()
        self._update(camera, segment=True, geomgroups=geomgroups)
        mujoco.mjr_render(self._rect, self._scn, self._mjr)
        mujoco.mjr_readPixels(self._rgb, self._depth, self._rect, self._mjr)
        raw = np.flipud(self._depth)
        seg = np.flipud(self._rgb).astype(np.int32)
        segid = seg[..., 0] | (seg[..., 1] << 8) | (seg[..., 2] << 16)
        # segid 0 is the background; geom k of the scene has segid (its segid) + 1
        n = self._scn.ngeom
        lut_geom = np.full(n + 2, -1, np.int32)
        for k in range(n):
            g = self._scn.geoms[k]
            if g.segid >= 0 and g.objtype == mujoco.mjtObj.mjOBJ_GEOM:
                lut_geom[g.segid + 1] = g.objid
        geom_ids = lut_geom[np.clip(segid, 0, n + 1)]
        label_lut = np.r_[self.scene.geom_label, np.int32(0)]  # index -1 -> label 0
        labels = label_lut[geom_ids].astype(np.int32)
        depth = self._metric_depth(raw)
        depth[geom_ids < 0] = 0.0
        return depth, labels, geom_ids

    def render(self, camera: str) -> RenderedFrame:
        """RGB, depth and labels of a named camera at the scene's current state."""
        rgb = self.render_rgb(camera)
        depth, labels, geom_ids = self.render_depth_labels(camera)
        return RenderedFrame(rgb, depth, labels, geom_ids,
                             self.scene.camera_intrinsics(camera, self.width, self.height))
