"""TSDF fusion (Eqs. 6.10-6.16) and mesh ray casting on analytic scenes."""

from __future__ import annotations

import numpy as np
import pytest

from algorithms.errors import ValidationError
from algorithms.reconstruction.fruit_cloud import choose_keyframes, masked_points
from algorithms.reconstruction.fusion import (
    FusionParams,
    Mesh,
    MeshRenderer,
    MultiResolutionParams,
    MultiResolutionTsdf,
    TsdfVolume,
)
from algorithms.types import CameraIntrinsics

K = CameraIntrinsics(160, 120, 140.0, 140.0, 79.5, 59.5)
CENTRE = np.array([0.0, 0.0, 0.8])
RADIUS = 0.12


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """world_from_camera for an OpenCV camera (z forward, y down) at ``eye`` facing ``target``."""
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, -1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], 1)
    pose[:3, 3] = eye
    return pose


def sphere_depth(pose: np.ndarray, wall_z: float | None = 1.1) -> tuple[np.ndarray, np.ndarray]:
    """Exact depth and colour of a sphere (red/green by side) in front of a wall ``z = wall_z``."""
    v, u = np.mgrid[0:K.height, 0:K.width].astype(np.float64)
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], -1)
    d = d_cam @ pose[:3, :3].T
    o = pose[:3, 3]
    oc = o - CENTRE
    b = np.einsum("hwk,k->hw", d, oc)
    a = np.einsum("hwk,hwk->hw", d, d)
    disc = b ** 2 - a * (oc @ oc - RADIUS ** 2)
    t = np.where(disc >= 0, (-b - np.sqrt(np.maximum(disc, 0))) / a, np.inf)
    rgb = np.zeros((K.height, K.width, 3), np.uint8)
    if wall_z is not None:
        tw = (wall_z - o[2]) / d[..., 2]
        wall = tw < t
        t = np.where(wall, tw, t)
        rgb[wall] = (40, 40, 200)
    hit = np.isfinite(t)
    p = o + d * t[..., None]
    sphere = hit & ~(rgb[..., 2] == 200)
    rgb[sphere] = np.where((p[sphere, 0] > 0)[:, None], [200, 30, 30], [30, 200, 30])
    depth = np.where(hit, t, 0).astype(np.float32)  # t is the depth: d_cam has z = 1
    return depth, rgb


def poses(n: int = 8) -> list[np.ndarray]:
    out = []
    for a in np.linspace(-0.5, 0.5, n):
        eye = CENTRE + 0.55 * np.array([np.sin(a), 0.15, -np.cos(a)])
        out.append(look_at(eye, CENTRE))
    return out


# Eq. 6.12's distance along the ray (0.27 mm median error here) beats Open3D's projective
# distance (1.07 mm), which overestimates the distance where rays graze the sphere
@pytest.mark.parametrize("weighting, tolerance_m", [("dissertation", 0.0005),
                                                     ("constant", 0.0015)])
def test_fused_sphere_mesh_lies_on_the_sphere_and_keeps_its_colours(weighting, tolerance_m):
    vol = TsdfVolume(FusionParams(voxel_size_m=0.004, weighting=weighting, depth_min_m=0.1,
                                  depth_max_m=2.0))
    for pose in poses():
        depth, rgb = sphere_depth(pose)
        vol.integrate(depth, rgb, K, pose)
    mesh = vol.mesh()
    assert len(mesh.triangles) > 1000
    r = np.linalg.norm(mesh.vertices - CENTRE, axis=1)
    on_sphere = r < RADIUS + 0.02
    assert on_sphere.sum() > 500
    assert np.median(np.abs(r[on_sphere] - RADIUS)) < tolerance_m
    # colours of the two halves survive the weighted average (Eq. 6.16)
    right = on_sphere & (mesh.vertices[:, 0] > 0.03)
    assert np.median(mesh.colors[right, 0]) > 0.7 and np.median(mesh.colors[right, 1]) < 0.2


def test_eq_6_13_weights_fall_linearly_behind_the_surface():
    p = FusionParams(voxel_size_m=0.01, depth_min_m=0.1, depth_max_m=2.0, weighting="dissertation")
    vol = TsdfVolume(p)
    pose = np.eye(4)
    depth = np.full((K.height, K.width), 0.805, np.float32)  # between voxel centres
    vol.integrate(depth, None, K, pose)
    grid = vol.grid
    hm = grid.hashmap()
    coords, idx = grid.voxel_coordinates_and_flattened_indices(hm.active_buf_indices())
    coords, idx = coords.numpy(), idx.numpy().ravel()
    w = grid.attribute("weight").numpy().reshape(-1)[idx]
    tsdf = grid.attribute("tsdf").numpy().reshape(-1)[idx]
    axis = (np.abs(coords[:, 0]) < 1e-6) & (np.abs(coords[:, 1]) < 1e-6)
    z, w_axis, d_axis = coords[axis, 2], w[axis], tsdf[axis]
    phi, delta = p.trunc_m, p.delta_fraction * p.voxel_size_m
    for zi, wi, di in zip(z, w_axis, d_axis):
        sdf = 0.805 - zi  # on the optical axis the ray distance is the depth difference
        if sdf < -phi:
            assert wi == 0
            continue
        expect_w = 1.0 if -sdf <= delta else (phi + sdf) / (phi - delta)
        assert wi == pytest.approx(expect_w, abs=1e-5)
        assert di == pytest.approx(min(sdf / phi, 1.0), abs=1e-5)
    assert np.any((w_axis > 0) & (w_axis < 1))  # the linear fall of Eq. 6.13 was exercised


def test_rendered_mesh_depth_matches_the_scene():
    vol = TsdfVolume(FusionParams(voxel_size_m=0.004, depth_min_m=0.1, depth_max_m=2.0))
    ps = poses()
    for pose in ps:
        depth, rgb = sphere_depth(pose)
        vol.integrate(depth, rgb, K, pose)
    renderer = MeshRenderer(vol.mesh())
    depth, rgb = sphere_depth(ps[3])
    r_rgb, r_depth = renderer.render(K, ps[3])
    both = (depth > 0) & (r_depth > 0)
    assert both.mean() > 0.8
    assert np.median(np.abs(r_depth[both] - depth[both])) < 0.002
    same = np.all(np.abs(r_rgb[both].astype(int) - rgb[both]) < 60, axis=1)
    assert same.mean() > 0.9


def test_empty_depth_is_a_no_op_and_bad_frames_are_named():
    vol = TsdfVolume(FusionParams())
    vol.integrate(np.zeros((K.height, K.width), np.float32), None, K, np.eye(4))
    assert vol.blocks == 0 and vol.frames == 1
    assert len(vol.mesh().triangles) == 0
    with pytest.raises(ValidationError, match="depth_m: expected shape"):
        vol.integrate(np.zeros((10, 10), np.float32), None, K, np.eye(4))
    bad = np.zeros((K.height, K.width), np.float32)
    bad[0, 0] = np.nan
    with pytest.raises(ValidationError, match="NaN"):
        vol.integrate(bad, None, K, np.eye(4))
    with pytest.raises(ValidationError, match="world_from_camera"):
        vol.integrate(np.zeros((K.height, K.width), np.float32), None, K, np.eye(3))
    with pytest.raises(ValidationError, match="rgb"):
        vol.integrate(np.ones((K.height, K.width), np.float32),
                      np.zeros((K.height, K.width, 3), np.float32), K, np.eye(4))
    with pytest.raises(ValidationError, match="no triangles"):
        MeshRenderer(Mesh(np.zeros((0, 3)), np.zeros((0, 3), np.int32),
                          np.zeros((0, 3), np.float32)))
    with pytest.raises(ValidationError, match="weighting"):
        FusionParams(weighting="mean")  # type: ignore[arg-type]


def test_masked_points_back_project_onto_the_sphere_and_keyframes_need_baseline():
    pose = poses()[2]
    depth, _ = sphere_depth(pose, wall_z=None)
    mask = depth > 0
    pts = masked_points(depth, mask, K, pose)
    assert len(pts) == mask.sum()
    assert np.allclose(np.linalg.norm(pts - CENTRE, axis=1), RADIUS, atol=1e-4)
    with pytest.raises(ValidationError, match="mask"):
        masked_points(depth, mask.astype(np.uint8), K, pose)
    positions = np.array([[0, 0, 0], [0.01, 0, 0], [0.2, 0, 0]], float)
    assert choose_keyframes([500, 900, 300], positions, min_baseline_m=0.1) == (1, 2)
    from algorithms.errors import EstimationFailure

    with pytest.raises(EstimationFailure, match="second frame"):
        choose_keyframes([500, 900, 0], positions, min_baseline_m=0.1)


# --------------------------------------------------------------------------------------------
# multi-resolution fusion
# --------------------------------------------------------------------------------------------

_FINE = FusionParams(voxel_size_m=0.004, depth_min_m=0.1, depth_max_m=2.0)


def _fuse_multi(multi: MultiResolutionParams, fine_sphere: bool = False) -> MultiResolutionTsdf:
    vol = MultiResolutionTsdf(_FINE, multi)
    for pose in poses():
        depth, rgb = sphere_depth(pose)
        mask = (rgb[..., 2] != 200) & (depth > 0) if fine_sphere else None
        vol.integrate(depth, rgb, K, pose, fine_mask=mask)
    return vol


def _sphere_error(mesh: Mesh) -> tuple[float, int]:
    r = np.linalg.norm(mesh.vertices - CENTRE, axis=1)
    on = r < RADIUS + 0.02
    return float(np.median(np.abs(r[on] - RADIUS))), int(on.sum())


def test_multi_resolution_puts_the_near_sphere_fine_and_the_far_wall_coarse():
    """The sphere is 0.4-0.7 m from the cameras, the wall 0.8-0.9 m: with bands from 0.75 m
    the sphere lands in the 4 mm grid, the wall in the 8 mm one; the joined mesh holds both."""
    vol = _fuse_multi(MultiResolutionParams(levels=2, fine_depth_m=0.75, overlap=0.0))
    fine, coarse = vol.volumes
    assert coarse.params.voxel_size_m == pytest.approx(0.008)
    mesh = vol.mesh()
    err, n = _sphere_error(mesh)
    assert n > 500 and err < 0.0015
    wall = np.abs(mesh.vertices[:, 2] - 1.1) < 0.01
    assert wall.sum() > 200
    # the wall comes from the coarse grid, but where a fine block reaches it (a block is
    # 32 mm, and the wall's nearest pixels are within the fine band)
    in_fine = fine.has_blocks(mesh.vertices[wall])
    assert in_fine.mean() < 0.5, in_fine.mean()
    single = TsdfVolume(_FINE)
    for pose in poses():
        single.integrate(*sphere_depth(pose), K, pose)
    assert vol.voxel_bytes < single.voxel_bytes


def test_fine_mask_keeps_the_fruit_at_the_finest_voxel():
    """All depths in the coarse band; the sphere's pixels, masked, still go to the fine grid."""
    coarse_only = _fuse_multi(MultiResolutionParams(levels=2, fine_depth_m=0.2, overlap=0.0))
    masked = _fuse_multi(MultiResolutionParams(levels=2, fine_depth_m=0.2, overlap=0.0),
                         fine_sphere=True)
    assert coarse_only.volumes[0].blocks == 0 and masked.volumes[0].blocks > 0
    err_masked, _ = _sphere_error(masked.mesh())
    err_coarse, _ = _sphere_error(coarse_only.mesh())
    assert err_masked < 0.0015 and err_masked < err_coarse


def test_multi_resolution_params_and_bands():
    m = MultiResolutionParams(levels=3, fine_depth_m=1.0, overlap=0.1)
    assert m.band(0) == (0.0, pytest.approx(1.1))
    assert m.band(1) == (pytest.approx(0.9), pytest.approx(2.2))
    assert m.band(2)[1] == np.inf
    for kwargs, field in (({"levels": 0}, "levels"), ({"fine_depth_m": -1}, "fine_depth_m"),
                          ({"overlap": 1.0}, "overlap"), ({"levels": True}, "levels")):
        with pytest.raises(ValidationError, match=field):
            MultiResolutionParams(**kwargs)
    vol = MultiResolutionTsdf(_FINE, MultiResolutionParams(levels=2))
    depth, rgb = sphere_depth(poses()[0])
    with pytest.raises(ValidationError, match="fine_mask"):
        vol.integrate(depth, rgb, K, poses()[0], fine_mask=np.ones(3, bool))
    assert len(vol.mesh().triangles) == 0 and vol.blocks == [0, 0]
