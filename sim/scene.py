"""Programmatic MuJoCo scenes with semantic labels and named readouts.

Scenes are built with :class:`mujoco.MjSpec` (never by editing XML strings). A
:class:`SceneBuilder` records, for every geom it adds, the semantic label the scene declares for
it; the compiled :class:`Scene` maps MuJoCo geom ids to those labels, so the renderer can return a
per-pixel label image with exact ground truth.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from algorithms.types import CameraIntrinsics, Pose
from sim.errors import SceneError

__all__ = [
    "BACKGROUND_LABEL",
    "CV_FROM_MJCAM",
    "Scene",
    "SceneBuilder",
    "intrinsics_from_camera",
]

#: Label 0 of every scene: pixels where no geom was hit (sky, beyond the far plane).
BACKGROUND_LABEL = "none"

#: MuJoCo cameras look along their local -z with y up; OpenCV cameras look along +z with y down.
CV_FROM_MJCAM = np.diag([1.0, -1.0, -1.0])


class SceneBuilder:
    """Builds a :class:`Scene` through :class:`mujoco.MjSpec`.

    Parameters
    ----------
    name : str
        Model name.
    labels : sequence of str
        Semantic labels the scene declares (``"none"``, label 0, is added first).
    timestep_s : float
        Physics time step.
    offscreen_size : (int, int)
        Largest image ``(width, height)`` the renderer may be asked for.

    Notes
    -----
    Angles given to the spec (``euler``, ``axisangle``, joint ranges) are in radians: the builder
    sets ``compiler.degree = False``. Camera ``fovy`` stays in degrees, as MuJoCo defines it.

    Examples
    --------
    >>> b = SceneBuilder("demo", labels=["floor"])
    >>> _ = b.add_geom(b.world, name="floor", label="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
    ...                size=[1, 1, 0.1])
    >>> b.compile().labels
    ('none', 'floor')
    """

    def __init__(self, name: str, *, labels: Sequence[str], timestep_s: float = 0.005,
                 offscreen_size: tuple[int, int] = (640, 480)) -> None:
        if BACKGROUND_LABEL in labels:
            raise SceneError(f"label {BACKGROUND_LABEL!r} is reserved for 'nothing hit'")
        if len(set(labels)) != len(labels):
            raise SceneError(f"labels must be unique, got {list(labels)}")
        self.spec = mujoco.MjSpec()
        self.spec.modelname = name
        self.spec.compiler.degree = False  # angles in radians, as everywhere in the testbed
        self.spec.option.timestep = float(timestep_s)
        self.spec.visual.global_.offwidth = int(offscreen_size[0])
        self.spec.visual.global_.offheight = int(offscreen_size[1])
        # no multisampling: label images must carry exact ids, and MSAA costs about half of
        # the frame time on Mesa's software renderer (cameras add their own blur)
        self.spec.visual.quality.offsamples = 0
        self.labels: tuple[str, ...] = (BACKGROUND_LABEL, *labels)
        self._geom_label: dict[str, str] = {}

    @property
    def world(self) -> Any:
        """The world body (``MjsBody``)."""
        return self.spec.worldbody

    def add_body(self, parent: Any, *, name: str, **kwargs: Any) -> Any:
        """Add a named body below ``parent``; keyword arguments go to ``MjsBody``."""
        if not name:
            raise SceneError("every body must be named")
        return parent.add_body(name=name, **kwargs)

    def add_geom(self, parent: Any, *, name: str, label: str, **kwargs: Any) -> Any:
        """Add a named geom carrying a semantic ``label``; keyword arguments go to ``MjsGeom``."""
        if not name:
            raise SceneError("every geom must be named")
        if label not in self.labels[1:]:
            raise SceneError(f"geom {name!r}: unknown label {label!r}; the scene declares "
                             f"{list(self.labels[1:])}")
        if name in self._geom_label:
            raise SceneError(f"geom name {name!r} is used twice")
        self._geom_label[name] = label
        return parent.add_geom(name=name, **kwargs)

    def add_checker_material(self, name: str, rgb1: Sequence[float], rgb2: Sequence[float], *,
                             repeat: tuple[float, float] = (1.0, 1.0), texture_size: int = 256,
                             builtin: int = mujoco.mjtBuiltin.mjBUILTIN_CHECKER) -> str:
        """Add a built-in 2-D texture (checker by default) and a material that uses it."""
        tex = self.spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                    builtin=builtin, rgb1=list(rgb1), rgb2=list(rgb2),
                                    width=texture_size, height=texture_size)
        mat = self.spec.add_material(name=name, texrepeat=list(repeat))
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        return name

    def add_image_material(self, name: str, rgb: NDArray[np.uint8], *,
                           repeat: tuple[float, float] = (1.0, 1.0)) -> str:
        """Add a texture from an (H, W, 3) uint8 image and a material using it."""
        img = np.ascontiguousarray(rgb, dtype=np.uint8)
        if img.ndim != 3 or img.shape[2] != 3:
            raise SceneError(f"texture {name!r}: expected (H, W, 3) uint8, got {img.shape}")
        tex = self.spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D,
                                    width=img.shape[1], height=img.shape[0], nchannel=3)
        tex.data = img.tobytes()
        mat = self.spec.add_material(name=name, texrepeat=list(repeat))
        mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
        return name

    def compile(self) -> Scene:
        """Compile the spec into a :class:`Scene`.

        Raises
        ------
        SceneError
            With MuJoCo's own message when compilation fails.
        """
        try:
            model = self.spec.compile()
        except ValueError as exc:
            raise SceneError(f"scene {self.spec.modelname!r} failed to compile: {exc}") from None
        lut = np.zeros(model.ngeom, dtype=np.int32)
        label_id = {n: i for i, n in enumerate(self.labels)}
        for gid in range(model.ngeom):
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, gid)
            if gname is None or gname not in self._geom_label:
                raise SceneError(f"geom {gid} ({gname!r}) was not added through "
                                 "SceneBuilder.add_geom and has no label")
            lut[gid] = label_id[self._geom_label[gname]]
        return Scene(model, self.labels, lut)


@dataclass(eq=False)
class Scene:
    """A compiled MuJoCo world with named readouts.

    Attributes
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData
    labels : tuple of str
        Semantic label names; label id i is ``labels[i]``, 0 is ``"none"``.
    geom_label : (ngeom,) int32 ndarray
        Label id of each geom.
    """

    model: mujoco.MjModel
    labels: tuple[str, ...]
    geom_label: NDArray[np.int32]

    def __post_init__(self) -> None:
        self.data = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self.data)

    # -- names --------------------------------------------------------------------------------
    def _id(self, kind: int, name: str, what: str) -> int:
        i = mujoco.mj_name2id(self.model, kind, name)
        if i < 0:
            names = [mujoco.mj_id2name(self.model, kind, k) for k in range(self._count(kind))]
            raise SceneError(f"no {what} named {name!r}; available: {names}")
        return i

    def _count(self, kind: int) -> int:
        return {mujoco.mjtObj.mjOBJ_BODY: self.model.nbody,
                mujoco.mjtObj.mjOBJ_CAMERA: self.model.ncam,
                mujoco.mjtObj.mjOBJ_GEOM: self.model.ngeom}.get(kind, 0)

    def camera_id(self, name: str) -> int:
        """Id of a named camera."""
        return self._id(mujoco.mjtObj.mjOBJ_CAMERA, name, "camera")

    def body_id(self, name: str) -> int:
        """Id of a named body."""
        return self._id(mujoco.mjtObj.mjOBJ_BODY, name, "body")

    def label_id(self, label: str) -> int:
        """Id of a semantic label."""
        if label not in self.labels:
            raise SceneError(f"no label {label!r}; the scene declares {list(self.labels)}")
        return self.labels.index(label)

    # -- physics ------------------------------------------------------------------------------
    @property
    def time_s(self) -> float:
        """Simulation time."""
        return float(self.data.time)

    def step(self, n: int = 1) -> None:
        """Advance the physics by ``n`` steps."""
        mujoco.mj_step(self.model, self.data, nstep=int(n))

    def forward(self) -> None:
        """Recompute derived quantities (kinematics, sensors) without advancing time."""
        mujoco.mj_forward(self.model, self.data)

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far, by name, that occurred at least once."""
        out = {}
        for i, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(i).name] = int(w.number)
        return out

    # -- readouts -----------------------------------------------------------------------------
    def body_pose(self, name: str) -> Pose:
        """``world_from_body`` of a named body."""
        i = self.body_id(name)
        # MuJoCo keeps body frames orthonormal: no need to check them at 200 Hz
        return Pose.trusted(self.data.xmat[i].reshape(3, 3).copy(), self.data.xpos[i].copy())

    def camera_pose(self, name: str) -> Pose:
        """``world_from_camera`` of a named camera, camera frame in OpenCV's convention."""
        i = self.camera_id(name)
        world_from_mjcam = self.data.cam_xmat[i].reshape(3, 3)
        return Pose.trusted(world_from_mjcam @ CV_FROM_MJCAM, self.data.cam_xpos[i].copy())

    def set_mocap_pose(self, body: str, world_from_body: Pose) -> None:
        """Place a mocap body (call :meth:`forward` before reading or rendering)."""
        i = self.body_id(body)
        m = int(self.model.body_mocapid[i])
        if m < 0:
            raise SceneError(f"body {body!r} is not a mocap body")
        self.data.mocap_pos[m] = world_from_body.translation
        self.data.mocap_quat[m] = world_from_body.quaternion_wxyz

    def place_camera_rig(self, body: str, camera: str, world_from_camera: Pose) -> None:
        """Move a mocap body so that its camera has the requested OpenCV pose, then forward."""
        i = self.camera_id(camera)
        body_from_mjcam = Pose.from_quaternion_wxyz(self.model.cam_quat[i], self.model.cam_pos[i])
        body_from_cam = body_from_mjcam @ Pose(CV_FROM_MJCAM, np.zeros(3))
        self.set_mocap_pose(body, world_from_camera @ body_from_cam.inverse())
        self.forward()

    def camera_intrinsics(self, name: str, width: int, height: int) -> CameraIntrinsics:
        """Intrinsics of a named camera rendered at ``width x height``."""
        return intrinsics_from_camera(self.model, self.camera_id(name), width, height)

    def geom_ids_with_label(self, labels: Iterable[str]) -> NDArray[np.int64]:
        """Geom ids whose label is one of ``labels``."""
        ids = [self.label_id(name) for name in labels]
        return np.nonzero(np.isin(self.geom_label, ids))[0]


def intrinsics_from_camera(model: mujoco.MjModel, cam_id: int, width: int,
                           height: int) -> CameraIntrinsics:
    """Pinhole intrinsics of MuJoCo camera ``cam_id`` rendered at ``width x height``.

    A camera given by ``fovy`` has square pixels and its principal point at the image centre
    (``fy = (H/2) / tan(fovy/2)``, ``cx = (W - 1)/2`` in OpenCV's pixel-centre convention). A
    camera given by ``sensorsize`` and ``focal``/``focalpixel`` uses those, scaled to the
    requested size, with ``principal`` offsets.
    """
    if not 0 <= cam_id < model.ncam:
        raise SceneError(f"camera id {cam_id} out of range [0, {model.ncam})")
    sensor = np.asarray(model.cam_sensorsize[cam_id], dtype=np.float64)
    if np.all(sensor > 0):
        focal = np.asarray(model.cam_intrinsic[cam_id][:2], dtype=np.float64)
        principal = np.asarray(model.cam_intrinsic[cam_id][2:4], dtype=np.float64)
        fx = focal[0] / sensor[0] * width
        fy = focal[1] / sensor[1] * height
        cx = (width - 1) / 2.0 - principal[0] / sensor[0] * width
        cy = (height - 1) / 2.0 - principal[1] / sensor[1] * height
        return CameraIntrinsics(width, height, fx, fy, cx, cy)
    return CameraIntrinsics.from_fovy(width, height, np.deg2rad(float(model.cam_fovy[cam_id])))

