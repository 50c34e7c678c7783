"""Volumetric fusion of RGB-D frames into a truncated signed distance field (dissertation 6.2.2).

FastFusion (Steinbruecker, Sturm and Cremers 2014), which chapter 6 uses, keeps signed distances
in sparse 8x8x8 voxel bricks allocated only near observed points, fuses them by Curless and
Levoy's weighted running average and meshes the zero level set by marching cubes. This module
does the same on Open3D's tensor :class:`open3d.t.geometry.VoxelBlockGrid` (a hash map of voxel
blocks, the natural engine here: rgbd-notes.md section 3), with two integration rules:

``weighting=FusionWeighting.DISSERTATION`` (``"dissertation"``)
    Eqs. 6.10-6.16 as written: each voxel centre of the frame's blocks is moved into the camera
    (Eq. 6.10), projected, and the depth at the nearest pixel gives the observed point on the same
    ray (Eq. 6.11); the signed distance is the *Euclidean* distance between the two along the ray,
    positive in front of the surface (Open3D's sign, so its marching cubes and ray caster read the
    field unchanged; the dissertation counts distances behind the surface as positive), truncated
    at ``Phi = trunc_multiplier * voxel`` (Eq. 6.12) and stored divided by ``Phi``. The weight is
    Eq. 6.13: 1 up to ``delta = voxel / 10`` behind the surface, falling linearly to 0 at ``Phi``
    behind it; voxels further behind are not touched. Distance, weight and colour are updated by
    Eqs. 6.14-6.16. Implemented with numpy on the grid's own attribute arrays.
``weighting=FusionWeighting.CONSTANT`` (``"constant"``, default)
    Open3D's C++ ``VoxelBlockGrid.integrate``: projective distance (depth minus voxel ``z``), weight
    1 for every voxel up to ``Phi`` behind the surface (Curless and Levoy with constant weights).

Why the default is the engine's rule (measured, ``field-mock-rgbd`` seed 1, truth masks, MSAC on
model-based clouds): with noise-free depth Eq. 6.12's ray distance is the more accurate (a fused
sphere's mesh 0.27 mm from the surface against 1.07 mm, ``tests/.../test_fusion.py``), but with
the Carmine's noise (sigma 1-3 mm, much larger than ``delta`` = 0.5 mm) Eq. 6.13 gives full
weight to readings that fall behind a voxel and less to those in front of it, which pulls the
fused surface away from the camera: fruit volumes came out -4.3 % and -4.8 % with it, -1.9 % and
-2.4 % with constant weights. ``benchmarks/bench_fusion.py`` measures both rules' speed and the
distance between their meshes.

FastFusion's multi-resolution octree (voxel size growing with depth) has an equivalent on voxel
blocks in :class:`MultiResolutionTsdf`: one block grid per level with voxels of ``v, 2v, 4v``,
each depth pixel fused into the level of its depth band (nearer than ``fine_depth_m`` at the
finest voxel, each further level covering twice the depth range, the bands overlapping a
little), pixels under a given mask (the fruit) always at the finest level; the mesh keeps each
level's triangles where no finer level holds blocks. Meshes come from Open3D's marching cubes
(:meth:`TsdfVolume.mesh`). :class:`MeshRenderer` renders RGB and depth images of a mesh at any
camera pose by ray casting (Open3D's :class:`open3d.t.geometry.RaycastingScene`, colours
interpolated barycentrically from the vertices): the model-based frames of 6.3.1, which the
chapter rendered with OpenGL.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from algorithms.checks import NON_NEGATIVE, coerce_enum, validated
from algorithms.errors import ValidationError
from algorithms.optional import require
from algorithms.types import CameraIntrinsics

__all__ = ["FusionParams", "FusionWeighting", "Mesh", "MeshRenderer", "MultiResolutionParams",
           "MultiResolutionTsdf", "TsdfVolume"]

#: Bytes per voxel of :class:`TsdfVolume`: float32 TSDF, weight and three colour channels.
VOXEL_BYTES = 20


class FusionWeighting(enum.StrEnum):
    """How :class:`TsdfVolume` integrates a frame (the module docstring gives both rules)."""

    #: Eqs. 6.10-6.16 as written: ray (Euclidean) signed distance and Eq. 6.13's weight, which
    #: falls from 1 at ``delta`` behind the surface to 0 at ``Phi``.
    DISSERTATION = "dissertation"
    #: Open3D's ``VoxelBlockGrid.integrate``: projective distance, weight 1 up to ``Phi``
    #: behind the surface (Curless and Levoy with constant weights).
    CONSTANT = "constant"


@dataclass(frozen=True, kw_only=True)
@validated(mesh_weight_threshold=NON_NEGATIVE)
class FusionParams:
    """Parameters of :class:`TsdfVolume`.

    Attributes
    ----------
    voxel_size_m : float
        Voxel edge (FastFusion's ``DEFAULT_SCALE``, 5 mm; the issue's speed bar is at 5 mm).
    trunc_multiplier : float
        Truncation ``Phi`` in voxels (6.2.2: "twice the voxel scale"; FastFusion's
        ``DISTANCETHRESHOLD`` 0.01 m at 5 mm voxels). Open3D's default is 8.
    delta_fraction : float
        ``delta`` of Eq. 6.13 as a fraction of the voxel size (6.2.2: one tenth).
    block_resolution : int
        Voxels per block edge (FastFusion's ``BRICKLENGTH`` 8, so 8^3 bricks).
    initial_blocks : int
        Blocks the hash map reserves at first; it grows when full.
    depth_min_m, depth_max_m : float
        Depths outside this range are ignored (the Carmine 1.09's 0.35-1.4 m, 6.3.1).
    weighting : FusionWeighting
        Integration rule (module docstring): Eqs. 6.12-6.13 as written, or Open3D's constant
        weights (default: measured to bias fruit volumes less under depth noise).
    mesh_weight_threshold : float
        Marching cubes skips voxels whose accumulated weight is below this (Open3D's default 3:
        a surface seen at least about three times).
    """

    voxel_size_m: float = 0.005
    trunc_multiplier: float = 2.0
    delta_fraction: float = 0.1
    block_resolution: int = 8
    initial_blocks: int = 20000
    depth_min_m: float = 0.35
    depth_max_m: float = 1.4
    weighting: FusionWeighting = FusionWeighting.CONSTANT
    mesh_weight_threshold: float = 1.0

    def __post_init__(self) -> None:
        for name in ("voxel_size_m", "trunc_multiplier", "depth_max_m"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValidationError(f"FusionParams.{name}: expected a positive number, got {v}")
        if not 0 <= self.delta_fraction < self.trunc_multiplier:
            raise ValidationError(f"FusionParams.delta_fraction: expected 0 <= delta < "
                                  f"trunc_multiplier, got {self.delta_fraction}")
        if not 0 <= self.depth_min_m < self.depth_max_m:
            raise ValidationError(f"FusionParams.depth_min_m: expected 0 <= min < max "
                                  f"({self.depth_max_m}), got {self.depth_min_m}")
        if self.block_resolution < 2 or self.initial_blocks < 1:
            raise ValidationError("FusionParams.block_resolution/initial_blocks: expected "
                                  f">= 2 and >= 1, got {self.block_resolution}, "
                                  f"{self.initial_blocks}")
        object.__setattr__(self, "weighting",
                           coerce_enum("FusionParams.weighting", self.weighting, FusionWeighting))

    @property
    def trunc_m(self) -> float:
        """``Phi`` in metres."""
        return self.trunc_multiplier * self.voxel_size_m


@dataclass(frozen=True, eq=False)
class Mesh:
    """A triangle mesh in world coordinates.

    Attributes
    ----------
    vertices : (V, 3) float64 ndarray, metres
    triangles : (T, 3) int32 ndarray of vertex indices
    colors : (V, 3) float32 ndarray in [0, 1]
    """

    vertices: NDArray[np.float64]
    triangles: NDArray[np.int32]
    colors: NDArray[np.float32]

    def __post_init__(self) -> None:
        v, t, c = (np.asarray(x) for x in (self.vertices, self.triangles, self.colors))
        if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or c.shape != v.shape:
            raise ValidationError(f"Mesh: expected vertices (V, 3), triangles (T, 3), colors "
                                  f"(V, 3); got {v.shape}, {t.shape}, {c.shape}")
        if t.size and (t.min() < 0 or t.max() >= len(v)):
            raise ValidationError("Mesh.triangles: vertex index out of range")

    def to_open3d(self):
        """The mesh as an ``open3d.t.geometry.TriangleMesh`` (float32 positions)."""
        with require("open3d", extra="recon", purpose="Open3D meshes"):
            import open3d as o3d

        m = o3d.t.geometry.TriangleMesh()
        # Open3D's generated stubs make Tensor's dtype and device required; both default
        m.vertex.positions = o3d.core.Tensor(  # type: ignore[call-overload]
            self.vertices.astype(np.float32))
        m.vertex.colors = o3d.core.Tensor(  # type: ignore[call-overload]
            self.colors.astype(np.float32))
        m.triangle.indices = o3d.core.Tensor(  # type: ignore[call-overload]
            self.triangles.astype(np.int32))
        return m

    def write_ply(self, path) -> None:
        """Write a binary PLY with vertex colours (Open3D writer)."""
        with require("open3d", extra="recon", purpose="writing a PLY mesh"):
            import open3d as o3d

        legacy = self.to_open3d().to_legacy()
        # the stub types filename as os.PathLike; the binding takes str as well
        if not o3d.io.write_triangle_mesh(str(path),  # type: ignore[arg-type]
                                          legacy, write_ascii=False):
            raise OSError(f"{path}: Open3D could not write the mesh")


def _check_frame(depth_m: NDArray, rgb: NDArray | None, intrinsics: CameraIntrinsics,
                 world_from_camera: NDArray) -> tuple[NDArray, NDArray | None, NDArray]:
    depth = np.asarray(depth_m)
    shape = (intrinsics.height, intrinsics.width)
    if depth.shape != shape:
        raise ValidationError(f"depth_m: expected shape {shape} (the intrinsics' size), got "
                              f"{depth.shape}")
    if not np.all(np.isfinite(depth)):
        raise ValidationError("depth_m: contains NaN or infinite values (use 0 for missing)")
    if rgb is not None:
        rgb = np.asarray(rgb)
        if rgb.shape != shape + (3,) or rgb.dtype != np.uint8:
            raise ValidationError(f"rgb: expected {shape + (3,)} uint8, got {rgb.shape} "
                                  f"{rgb.dtype}")
    pose = np.asarray(world_from_camera, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValidationError(f"world_from_camera: expected a finite (4, 4) matrix, got shape "
                              f"{pose.shape}")
    return depth.astype(np.float32, copy=False), rgb, pose


class _Frame:
    """A checked frame and the Open3D tensors every grid it is fused into shares."""

    def __init__(self, o3d: Any, depth: NDArray[np.float32], rgb: NDArray[np.uint8] | None,
                 intrinsics: CameraIntrinsics, world_from_camera: NDArray[np.float64]) -> None:
        self._o3d = o3d
        self.depth, self.rgb, self.intrinsics = depth, rgb, intrinsics
        self.extrinsic = np.linalg.inv(world_from_camera)
        self.k_t = o3d.core.Tensor(intrinsics.K, o3d.core.float64)
        self.ext_t = o3d.core.Tensor(self.extrinsic, o3d.core.float64)
        self._colour: Any = None

    @property
    def colour_image(self) -> Any:
        """The colour as Open3D's float image in [0, 1] (grey without colour), made once."""
        if self._colour is None:
            colour = self.rgb if self.rgb is not None else \
                np.full(self.depth.shape + (3,), 128, np.uint8)
            self._colour = self._o3d.t.geometry.Image(self._o3d.core.Tensor(
                np.ascontiguousarray(colour, dtype=np.float32) / 255.0))  # stored x255
        return self._colour


class TsdfVolume:
    """A sparse voxel-block TSDF with colour (6.2.2), fused frame by frame.

    Parameters
    ----------
    params : FusionParams

    Examples
    --------
    >>> vol = TsdfVolume(FusionParams(voxel_size_m=0.01))          # doctest: +SKIP
    >>> for frame, pose in zip(frames, poses):                       # doctest: +SKIP
    ...     vol.integrate(frame.depth_m, frame.rgb, frame.intrinsics, pose.matrix)
    >>> mesh = vol.mesh()                                            # doctest: +SKIP
    """

    def __init__(self, params: FusionParams = FusionParams()) -> None:
        with require("open3d", extra="recon", purpose="TSDF fusion"):
            import open3d as o3d

        self.params = params
        self._o3d = o3d
        f32 = o3d.core.float32
        self._grid = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight", "color"), attr_dtypes=(f32, f32, f32),
            # the stub wants SizeVectors; the binding converts ints
            attr_channels=((1), (1), (3)),  # type: ignore[arg-type]
            voxel_size=params.voxel_size_m,
            block_resolution=params.block_resolution, block_count=params.initial_blocks,
            device=o3d.core.Device("CPU:0"))
        self.frames = 0

    @property
    def grid(self):
        """The underlying ``open3d.t.geometry.VoxelBlockGrid``."""
        return self._grid

    @property
    def blocks(self) -> int:
        """Allocated voxel blocks."""
        return int(self._grid.hashmap().size())

    @property
    def voxel_bytes(self) -> int:
        """Bytes of the allocated blocks' voxels (:data:`VOXEL_BYTES` each)."""
        return self.blocks * self.params.block_resolution ** 3 * VOXEL_BYTES

    def has_blocks(self, points: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each world point (N, 3) lies in an allocated block."""
        pts = np.asarray(points, dtype=np.float64)
        if len(pts) == 0 or self.blocks == 0:
            return np.zeros(len(pts), bool)
        o3d = self._o3d
        size = self.params.voxel_size_m * self.params.block_resolution
        keys = np.floor(pts / size).astype(np.int32)
        _, found = self._grid.hashmap().find(o3d.core.Tensor(keys))
        return found.numpy().astype(bool)

    def integrate(self, depth_m: NDArray[np.float32], rgb: NDArray[np.uint8] | None,
                  intrinsics: CameraIntrinsics, world_from_camera: NDArray[np.float64]) -> None:
        """Fuse one frame.

        Parameters
        ----------
        depth_m : (H, W) float32 ndarray
            Depth in metres along the optical axis, 0 = missing.
        rgb : (H, W, 3) uint8 ndarray or None
            Registered colour; None leaves the colour unchanged (grey for new voxels).
        intrinsics : CameraIntrinsics
            Of the depth image (size must match).
        world_from_camera : (4, 4) ndarray
            Camera pose (the inverse of the dissertation's ``T_t`` of Eq. 6.10).
        """
        depth, rgb, pose = _check_frame(depth_m, rgb, intrinsics, world_from_camera)
        self._integrate(_Frame(self._o3d, depth, rgb, intrinsics, pose))

    def _integrate(self, frame: _Frame, depth: NDArray[np.float32] | None = None) -> None:
        """Fuse a checked frame, optionally with ``depth`` in place of the frame's."""
        o3d = self._o3d
        p = self.params
        depth = frame.depth if depth is None else depth
        depth = np.where((depth >= p.depth_min_m) & (depth <= p.depth_max_m), depth,
                         np.float32(0)).astype(np.float32, copy=False)
        if not np.any(depth > 0):
            self.frames += 1
            return
        depth_img = o3d.t.geometry.Image(o3d.core.Tensor(depth))
        coords = self._grid.compute_unique_block_coordinates(
            depth_img, frame.k_t, frame.ext_t, 1.0, p.depth_max_m, p.trunc_multiplier)
        if p.weighting is FusionWeighting.CONSTANT:
            self._grid.integrate(coords, depth_img, frame.colour_image, frame.k_t, frame.k_t,
                                 frame.ext_t, 1.0, p.depth_max_m, p.trunc_multiplier)
        else:
            self._integrate_eq613(coords, depth, frame.rgb, frame.intrinsics, frame.extrinsic)
        self.frames += 1

    def _integrate_eq613(self, coords, depth: NDArray[np.float32], rgb: NDArray | None,
                         intrinsics: CameraIntrinsics, camera_from_world: NDArray) -> None:
        """Eqs. 6.10-6.16 on the voxels of the frame's blocks (module docstring)."""
        p = self.params
        hashmap = self._grid.hashmap()
        hashmap.activate(coords)
        buf, _ = hashmap.find(coords)
        buf = buf.numpy().astype(np.int64)
        res = p.block_resolution
        n_vox = res ** 3
        # voxel centres of the blocks, in block-local order x fastest (Open3D's layout)
        keys = coords.numpy().astype(np.float32)
        local = _block_local(res)                                    # (n_vox, 3), x fastest
        r = camera_from_world[:3, :3].astype(np.float32)
        t = camera_from_world[:3, 3].astype(np.float32)
        vs = np.float32(p.voxel_size_m)
        origin = (keys * (res * vs)) @ r.T + t                       # (B, 3) block corners
        offset = (local * vs) @ r.T                                  # (n_vox, 3)
        # voxel centres in the camera, one contiguous (B, n_vox) plane per axis (Eq. 6.10)
        x, y, z = (origin[:, a, None] + offset[None, :, a] for a in range(3))
        h, w = depth.shape
        fx, fy = np.float32(intrinsics.fx), np.float32(intrinsics.fy)
        cx, cy = np.float32(intrinsics.cx + 0.5), np.float32(intrinsics.cy + 0.5)
        with np.errstate(divide="ignore", invalid="ignore"):
            iz = np.float32(1) / z
            uf = x * iz * fx + cx                                    # + 0.5: floor = round
            vf = y * iz * fy + cy
        inside = (z > 0) & (uf >= 0) & (uf < w) & (vf >= 0) & (vf < h)
        sel = np.flatnonzero(inside)
        pix = vf.ravel()[sel].astype(np.int32) * w + uf.ravel()[sel].astype(np.int32)
        d_obs = depth.ravel()[pix]                                   # Eq. 6.11, nearest pixel
        zi = z.ravel()[sel]
        phi = np.float32(p.trunc_m)
        # the ray distance is the depth difference times |pc| / z >= 1: a cheap first cut
        ok = (d_obs > 0) & (d_obs - zi >= -phi)
        sel, pix, d_obs, zi = sel[ok], pix[ok], d_obs[ok], zi[ok]
        xi, yi = x.ravel()[sel], y.ravel()[sel]
        ray = np.sqrt(xi * xi + yi * yi + zi * zi) / zi
        sdf = (d_obs - zi) * ray            # Euclidean, along the ray; > 0 in front (Open3D's)
        delta = np.float32(p.delta_fraction * p.voxel_size_m)
        wt = np.minimum(np.float32(1), (phi + sdf) / (phi - delta))  # Eq. 6.13
        good = wt > 0
        sel, pix, sdf, wt = sel[good], pix[good], sdf[good], wt[good]
        d = np.minimum(sdf / phi, np.float32(1))                     # Eq. 6.12, / Phi
        flat = buf[sel // n_vox] * n_vox + sel % n_vox
        tsdf = self._grid.attribute("tsdf").numpy().reshape(-1)
        weight = self._grid.attribute("weight").numpy().reshape(-1)
        w_old = weight[flat]
        w_new = w_old + wt                                           # Eq. 6.14
        tsdf[flat] = (tsdf[flat] * w_old + d * wt) / w_new           # Eq. 6.15
        if rgb is not None:
            colour = self._grid.attribute("color").numpy().reshape(-1, 3)
            obs = rgb.reshape(-1, 3)[pix].astype(np.float32)         # stored 0-255, as Open3D
            a = (w_old / w_new)[:, None]
            colour[flat] = colour[flat] * a + obs * (1 - a)          # Eq. 6.16
        weight[flat] = w_new

    def mesh(self) -> Mesh:
        """Marching-cubes mesh of the zero level set (Open3D), world coordinates."""
        if self.blocks == 0:
            return _empty_mesh()
        m = self._grid.extract_triangle_mesh(weight_threshold=self.params.mesh_weight_threshold)
        if "positions" not in m.vertex or m.vertex.positions.shape[0] == 0:
            return _empty_mesh()
        verts = m.vertex.positions.numpy().astype(np.float64)
        cols = (m.vertex.colors.numpy().astype(np.float32) if "colors" in m.vertex
                else np.full(verts.shape, 0.5, np.float32))
        return Mesh(verts, m.triangle.indices.numpy().astype(np.int32), np.clip(cols, 0, 1))


@dataclass(frozen=True, kw_only=True)
class MultiResolutionParams:
    """Levels of :class:`MultiResolutionTsdf` (FastFusion's voxel size growing with depth).

    Attributes
    ----------
    levels : int
        Grids with voxels ``v * 2^l``, ``l = 0 .. levels - 1`` (3: 5, 10 and 20 mm at the
        default 5 mm).
    fine_depth_m : float
        Pixels nearer than this go to the finest level; level ``l > 0`` takes the depths in
        ``[fine_depth_m 2^(l-1), fine_depth_m 2^l)``, the last level all beyond. 1 m: Kinect
        depth noise grows from about 3 mm at 1 m to 12 mm at 2 m and 40 mm at 4 m (Nguyen et
        al. 2012), so the voxel can double with each band and stay below the noise.
    overlap : float
        Each band reaches this fraction beyond its edges, so that voxels near a band edge are
        fused in both levels (0.1).
    """

    levels: int = 3
    fine_depth_m: float = 1.0
    overlap: float = 0.1

    def __post_init__(self) -> None:
        if isinstance(self.levels, bool) or not isinstance(self.levels, int) or \
                not 1 <= self.levels <= 6:
            raise ValidationError(f"MultiResolutionParams.levels: expected an integer 1..6, got "
                                  f"{self.levels!r}")
        if not (np.isfinite(self.fine_depth_m) and self.fine_depth_m > 0):
            raise ValidationError("MultiResolutionParams.fine_depth_m: expected a positive "
                                  f"number, got {self.fine_depth_m!r}")
        if not (np.isfinite(self.overlap) and 0 <= self.overlap < 1):
            raise ValidationError("MultiResolutionParams.overlap: expected a number in [0, 1), "
                                  f"got {self.overlap!r}")

    def band(self, level: int) -> tuple[float, float]:
        """Depth range ``[lo, hi)`` of ``level``, overlap included."""
        lo = 0.0 if level == 0 else self.fine_depth_m * 2.0 ** (level - 1)
        hi = np.inf if level == self.levels - 1 else self.fine_depth_m * 2.0 ** level
        return lo * (1 - self.overlap), hi * (1 + self.overlap)


class MultiResolutionTsdf:
    """TSDF grids at several voxel sizes, each fed the depth band it resolves (module docstring).

    Parameters
    ----------
    params : FusionParams
        Of the finest level; level ``l`` doubles ``voxel_size_m`` ``l`` times (the truncation
        in voxels, so in metres it doubles too).
    multi : MultiResolutionParams

    Examples
    --------
    >>> vol = MultiResolutionTsdf(FusionParams(depth_max_m=4.0))     # doctest: +SKIP
    >>> vol.integrate(frame.depth_m, frame.rgb, k, pose, fine_mask=fruit)  # doctest: +SKIP
    >>> mesh = vol.mesh()                                            # doctest: +SKIP
    """

    def __init__(self, params: FusionParams = FusionParams(),
                 multi: MultiResolutionParams = MultiResolutionParams()) -> None:
        self.params = params
        self.multi = multi
        self.volumes = [TsdfVolume(dataclasses.replace(
            params, voxel_size_m=params.voxel_size_m * 2 ** level,
            initial_blocks=max(1, params.initial_blocks >> level)))
            for level in range(multi.levels)]
        self.frames = 0

    @property
    def blocks(self) -> list[int]:
        """Allocated blocks per level."""
        return [v.blocks for v in self.volumes]

    @property
    def voxel_bytes(self) -> int:
        """Bytes of every level's allocated voxels."""
        return sum(v.voxel_bytes for v in self.volumes)

    def integrate(self, depth_m: NDArray[np.float32], rgb: NDArray[np.uint8] | None,
                  intrinsics: CameraIntrinsics, world_from_camera: NDArray[np.float64], *,
                  fine_mask: NDArray[np.bool_] | None = None) -> None:
        """Fuse one frame, each pixel into the level of its depth band.

        Parameters
        ----------
        depth_m, rgb, intrinsics, world_from_camera
            As :meth:`TsdfVolume.integrate`.
        fine_mask : (H, W) bool ndarray, optional
            Pixels fused at the finest level whatever their depth (the fruit), and in no other.
        """
        depth, rgb, pose = _check_frame(depth_m, rgb, intrinsics, world_from_camera)
        frame = _Frame(self.volumes[0]._o3d, depth, rgb, intrinsics, pose)
        if fine_mask is not None:
            fine_mask = np.asarray(fine_mask)
            if fine_mask.shape != depth.shape or fine_mask.dtype != np.bool_:
                raise ValidationError(f"fine_mask: expected a {depth.shape} bool array, got "
                                      f"{fine_mask.shape} {fine_mask.dtype}")
        zero = np.float32(0)
        for level, vol in enumerate(self.volumes):
            lo, hi = self.multi.band(level)
            band = (depth >= lo) & (depth < hi)
            if fine_mask is not None:
                band = (band | fine_mask) if level == 0 else (band & ~fine_mask)
            vol._integrate(frame, np.where(band, depth, zero))
        self.frames += 1

    def mesh(self) -> Mesh:
        """Each level's marching-cubes mesh where no finer level has blocks, joined."""
        parts: list[Mesh] = []
        for level, vol in enumerate(self.volumes):
            m = vol.mesh()
            if level > 0 and len(m.triangles):
                centres = m.vertices[m.triangles].mean(axis=1)
                covered = np.zeros(len(centres), bool)
                for finer in self.volumes[:level]:
                    covered |= finer.has_blocks(centres)
                m = _keep_triangles(m, ~covered)
            parts.append(m)
        return _join(parts)


def _keep_triangles(mesh: Mesh, keep: NDArray[np.bool_]) -> Mesh:
    """The mesh with only the triangles ``keep`` (unused vertices dropped)."""
    tri = mesh.triangles[keep]
    used, inverse = np.unique(tri.ravel(), return_inverse=True)
    return Mesh(mesh.vertices[used], inverse.reshape(-1, 3).astype(np.int32), mesh.colors[used])


def _join(meshes: list[Mesh]) -> Mesh:
    if not meshes:
        return _empty_mesh()
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(np.concatenate([m.vertices for m in meshes]),
                np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]).astype(np.int32),
                np.concatenate([m.colors for m in meshes]))


def _block_local(res: int) -> NDArray[np.float32]:
    """Voxel offsets inside a block, in Open3D's order (index = x + res (y + res z))."""
    zz, yy, xx = np.meshgrid(np.arange(res), np.arange(res), np.arange(res), indexing="ij")
    return np.stack([xx, yy, zz], -1).reshape(-1, 3).astype(np.float32)


def _empty_mesh() -> Mesh:
    return Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32), np.zeros((0, 3), np.float32))


class MeshRenderer:
    """Ray-cast RGB and depth images of a mesh (the model-based frames of 6.3.1).

    Parameters
    ----------
    mesh : Mesh
    """

    def __init__(self, mesh: Mesh) -> None:
        with require("open3d", extra="recon", purpose="ray-casting a mesh"):
            import open3d as o3d

        if len(mesh.triangles) == 0:
            raise ValidationError("mesh: has no triangles to render")
        self._o3d = o3d
        self._mesh = mesh
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(mesh.to_open3d())

    def render(self, intrinsics: CameraIntrinsics, world_from_camera: NDArray[np.float64]
               ) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
        """RGB (H, W, 3) uint8 and depth (H, W) float32 metres along the optical axis, 0 = no hit.

        The colour of a hit is the barycentric blend of its triangle's vertex colours; no
        lighting, as the fused colours already are what the sensor saw.
        """
        o3d = self._o3d
        pose = np.asarray(world_from_camera, np.float64)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise ValidationError("world_from_camera: expected a finite (4, 4) matrix")
        rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
            o3d.core.Tensor(intrinsics.K, o3d.core.float64),
            o3d.core.Tensor(np.linalg.inv(pose), o3d.core.float64),
            intrinsics.width, intrinsics.height)
        ans = self._scene.cast_rays(rays)
        t_hit = ans["t_hit"].numpy()
        hit = np.isfinite(t_hit)
        # create_rays_pinhole's directions are K^-1 [u v 1] rotated, so t_hit is the depth z
        depth = np.where(hit, t_hit, 0).astype(np.float32)
        tri = ans["primitive_ids"].numpy()
        uv = ans["primitive_uvs"].numpy()
        rgb = np.zeros(t_hit.shape + (3,), np.uint8)
        if np.any(hit):
            corners = self._mesh.triangles[tri[hit]]
            c = self._mesh.colors
            a, b = uv[hit][:, :1], uv[hit][:, 1:2]
            col = (1 - a - b) * c[corners[:, 0]] + a * c[corners[:, 1]] + b * c[corners[:, 2]]
            rgb[hit] = np.clip(np.rint(col * 255), 0, 255).astype(np.uint8)
        return rgb, depth
