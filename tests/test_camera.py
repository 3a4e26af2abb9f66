"""Camera models, pose angles, serialisation, USD numbers and visibility helpers."""

import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hairgraph.hair.camera import (
    R0,
    CameraError,
    PinholeCamera,
    WeakPerspectiveCamera,
    camera_from_dict,
    camera_rotation,
    euler_from_pose,
    euler_from_rotation,
    head_depth_buffer,
    pose_matrix,
    project_mesh_outline,
    visible_points,
)
from hairgraph.hair.head_id import STANDARD_HEAD, HeadId, custom_head_id, mesh_digest
from hairgraph.hair.tuft import uv_sphere


def weak_camera(yaw=0.0, pitch=0.0, roll=0.0, s=2.5, tu=300.0, tv=200.0, size=(640, 480)):
    return WeakPerspectiveCamera(
        camera_rotation(yaw, pitch, roll), [0, 0, 1000], s, tu, tv, *size
    )


def pinhole_camera(yaw=0.0, pitch=0.0, roll=0.0, t=(10.0, -20.0, 900.0), size=(640, 480)):
    K = [[1300.0, 0.0, 330.0], [0.0, 1250.0, 230.0], [0.0, 0.0, 1.0]]
    return PinholeCamera(K, camera_rotation(yaw, pitch, roll), t, *size)


CAMERAS = [
    weak_camera(20, -10, 5),
    weak_camera(-150, 40, 170),
    pinhole_camera(15, 10, -5),
    pinhole_camera(-60, -30, 20, t=(-30, 15, 1200)),
]


@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: c.model)
def test_project_unproject_round_trip(cam):
    rng = np.random.default_rng(0)
    X = rng.normal(scale=80.0, size=(7, 11, 3))
    uv, depth = cam.project(X)
    assert uv.shape == (7, 11, 2) and depth.shape == (7, 11)
    np.testing.assert_allclose(cam.unproject(uv, depth), X, atol=1e-9)
    np.testing.assert_allclose(cam.to_camera(X)[..., 2], depth, atol=1e-12)
    np.testing.assert_allclose(cam.from_camera(cam.to_camera(X)), X, atol=1e-9)
    # float32 in -> float32 out, still accurate
    uv32, d32 = cam.project(X.astype(np.float32))
    assert uv32.dtype == np.float32 and d32.dtype == np.float32
    np.testing.assert_allclose(uv32, uv, atol=2e-3)
    # uv -> X -> uv at an arbitrary depth
    uv2 = rng.uniform(0, 400, size=(50, 2))
    d2 = rng.uniform(800, 1200, size=50)
    uv_back, d_back = cam.project(cam.unproject(uv2, d2))
    np.testing.assert_allclose(uv_back, uv2, atol=1e-9)
    np.testing.assert_allclose(d_back, d2, atol=1e-9)


def test_pinhole_matches_K_projection():
    cam = pinhole_camera(10, 5, 3)
    X = np.random.default_rng(1).normal(scale=50.0, size=(20, 3))
    h = (cam.K @ cam.to_camera(X).T).T
    np.testing.assert_allclose(cam.project(X)[0], h[:, :2] / h[:, 2:], atol=1e-9)
    behind, depth = cam.project(cam.from_camera([[1.0, 2.0, -100.0]]))
    assert depth[0] == pytest.approx(-100.0) and np.all(np.isnan(behind))


def test_weak_K_is_orthographic_intrinsics():
    cam = weak_camera(30, 10, -20, s=3.1, tu=12.0, tv=-7.0)
    X = np.random.default_rng(2).normal(scale=50.0, size=(20, 3))
    Xc = cam.to_camera(X)
    h = np.c_[Xc[:, :2], np.ones(len(X))] @ cam.K.T
    np.testing.assert_allclose(cam.project(X)[0], h[:, :2], atol=1e-9)


@pytest.mark.parametrize("model", ["weak", "pinhole"])
def test_frontal_camera_axes(model):
    cam = weak_camera() if model == "weak" else pinhole_camera(t=(0.0, 0.0, 900.0))
    o = np.zeros(3)
    (u0, v0), d0 = cam.project(o)[0], cam.project(o)[1]
    (ux, _), _ = cam.project([10.0, 0, 0])
    (_, vy), _ = cam.project([0, 10.0, 0])
    _, dz = cam.project([0, 0, 10.0])
    assert ux > u0  # the subject's left (+x) appears on the viewer's right
    assert vy < v0  # up (+y) is toward the top of the image
    assert dz < d0  # out of the face (+z) is toward the camera
    np.testing.assert_allclose(cam.view_direction, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(R0, np.diag([1, -1, -1]))


def test_pose_matrix_order_and_signs():
    z, y, x = np.eye(3)[2], np.eye(3)[1], np.eye(3)[0]
    np.testing.assert_allclose(pose_matrix(90, 0, 0) @ z, x, atol=1e-12)  # yaw: nose to +x
    np.testing.assert_allclose(pose_matrix(0, 90, 0) @ z, -y, atol=1e-12)  # pitch: nose down
    np.testing.assert_allclose(pose_matrix(0, 0, 90) @ x, y, atol=1e-12)  # roll about +z
    # Ry is applied first, then Rx: Rx(90) Ry(90) e_y = e_z (the other order gives e_x)
    np.testing.assert_allclose(pose_matrix(90, 90, 0) @ y, z, atol=1e-12)
    # Full order Rz(roll) Rx(pitch) Ry(yaw) = intrinsic Z-X-Y
    ref = Rotation.from_euler("ZXY", [10, 20, 30], degrees=True).as_matrix()
    np.testing.assert_allclose(pose_matrix(30, 20, 10), ref, atol=1e-12)
    np.testing.assert_allclose(camera_rotation(30, 20, 10), R0 @ ref, atol=1e-12)


def test_yaw_and_pitch_move_the_nose_in_the_image():
    nose = np.array([0.0, 0.0, 100.0])
    u0, v0 = weak_camera().project(nose)[0]
    u_yaw, _ = weak_camera(yaw=30).project(nose)[0]
    _, v_pitch = weak_camera(pitch=20).project(nose)[0]
    assert u_yaw > u0 + 50  # turning to the subject's left moves the nose to the viewer's right
    assert v_pitch > v0 + 50  # nodding down moves the nose down the image


def test_euler_round_trip():
    rng = np.random.default_rng(3)
    for ypr in rng.uniform([-180, -89, -180], [180, 89, 180], size=(200, 3)):
        np.testing.assert_allclose(euler_from_pose(pose_matrix(*ypr)), ypr, atol=1e-9)
        np.testing.assert_allclose(euler_from_rotation(camera_rotation(*ypr)), ypr, atol=1e-9)
    # gimbal lock still reproduces the rotation
    r = pose_matrix(25, 90, 10)
    np.testing.assert_allclose(pose_matrix(*euler_from_pose(r)), r, atol=1e-9)


@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: c.model)
def test_dict_round_trip(cam):
    d = json.loads(json.dumps(cam.to_dict()))
    assert d["model"] == cam.model and d["image_size"] == [640, 480]
    assert np.asarray(d["K"]).shape == (3, 3)
    back = camera_from_dict(d)
    assert type(back) is type(cam)
    X = np.random.default_rng(4).normal(scale=60.0, size=(30, 3))
    np.testing.assert_allclose(back.project(X)[0], cam.project(X)[0], atol=1e-12)
    np.testing.assert_allclose(back.project(X)[1], cam.project(X)[1], atol=1e-12)


def test_camera_from_dict_errors_name_the_source_and_field():
    good = weak_camera().to_dict()
    cases = [
        ({**good, "model": "fisheye"}, "model"),
        ({**good, "R": np.diag([1.0, 1.0, -1.0]).tolist()}, "'R'"),
        ({k: v for k, v in good.items() if k != "t"}, "'t'"),
        ({**good, "scale_px_per_mm": -1.0}, "scale_px_per_mm"),
        ({**good, "image_size": [640]}, "image_size"),
    ]
    for d, field in cases:
        with pytest.raises(CameraError) as info:
            camera_from_dict(d, source="shot/camera.json")
        msg = str(info.value)
        assert "shot/camera.json" in msg and field in msg and "\n" not in msg


def test_camera_from_dict_refuses_a_malformed_head_or_an_unknown_version():
    good = weak_camera().to_dict()
    cases = [
        ({**good, "head": "studio"}, "'head'"),
        ({**good, "head": {"name": "studio"}}, "'head'"),
        ({**good, "version": 3}, "'version'"),
    ]
    for d, field in cases:
        with pytest.raises(CameraError) as info:
            camera_from_dict(d, source="shot/camera.json")
        msg = str(info.value)
        assert "shot/camera.json" in msg and field in msg and "\n" not in msg


# ----------------------------------------------------------------------------------------------
# The head a camera was posed on
# ----------------------------------------------------------------------------------------------

SQUARE = (np.array([[-50, 0, 0], [50, 0, 0], [50, 100, 0], [-50, 100, 0]], np.float32),
          np.array([[0, 1, 2], [0, 2, 3]]))


@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: c.model)
def test_the_head_goes_through_the_description(cam):
    studio = custom_head_id("/shows/x/studio/head.json", *SQUARE)
    assert studio.name == "studio/head.json" and studio.digest.startswith("sha256:")
    posed = cam.with_head(studio)
    assert cam.head == STANDARD_HEAD and posed.head == studio  # a copy, the original unchanged
    np.testing.assert_array_equal(posed.K, cam.K)
    d = json.loads(json.dumps(posed.to_dict()))
    assert d["version"] == 2 and d["head"] == {"digest": studio.digest, "name": studio.name}
    back = camera_from_dict(d)
    assert back.head == studio and back.head.name == "studio/head.json"
    assert camera_from_dict(json.loads(json.dumps(cam.to_dict()))).head == STANDARD_HEAD


def test_a_version_1_description_is_on_the_standard_head():
    d = weak_camera().to_dict()
    del d["head"]
    d["version"] = 1
    back = camera_from_dict(d)
    assert back.head == STANDARD_HEAD and back.head.is_standard and str(back.head) == "standard"
    del d["version"]  # a hand-written description with neither
    assert camera_from_dict(d).head == STANDARD_HEAD


def test_the_mesh_digest_is_the_geometry():
    v, f = SQUARE
    assert mesh_digest(v, f) == mesh_digest(v.astype(np.float64), f.astype(np.int32))
    moved = v.copy()
    moved[2, 1] += 0.01
    assert mesh_digest(moved, f) != mesh_digest(v, f)
    assert mesh_digest(v, f[:, ::-1]) != mesh_digest(v, f)
    # the name is for messages: the same mesh from another file is the same head
    a, b = custom_head_id("a/head.json", v, f), custom_head_id("b/other.json", v, f)
    assert a == b and a.name != b.name and a != STANDARD_HEAD
    assert str(a) == f"a/head.json ({a.digest})"
    assert HeadId.from_dict(a.to_dict()) == a


def test_view_direction_at():
    cam = pinhole_camera(20, -5, 0)
    X = np.random.default_rng(5).normal(scale=50.0, size=(10, 3))
    d = cam.view_direction_at(X)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0)
    # moving along d toward the camera keeps the pixel and reduces depth
    uv, z = cam.project(X)
    uv2, z2 = cam.project(X + 50.0 * d)
    np.testing.assert_allclose(uv2, uv, atol=1e-9)
    assert np.all(z2 < z)
    wk = weak_camera(20, -5, 0)
    uv, z = wk.project(X)
    uv2, z2 = wk.project(X + 50.0 * wk.view_direction_at(X))
    np.testing.assert_allclose(uv2, uv, atol=1e-9)
    np.testing.assert_allclose(z2, z - 50.0, atol=1e-9)


@pytest.mark.parametrize("cam", CAMERAS, ids=lambda c: c.model)
def test_usd_camera_params_match_gf_camera(cam):
    from pxr import Gf

    p = cam.usd_camera_params()
    proj = Gf.Camera.Perspective if p["projection"] == "perspective" else Gf.Camera.Orthographic
    assert p["projection"] == ("perspective" if cam.model == "pinhole" else "orthographic")
    gf = Gf.Camera(
        Gf.Matrix4d(p["camera_to_world_usd"]), proj, p["horizontal_aperture"],
        p["vertical_aperture"], p["horizontal_aperture_offset"], p["vertical_aperture_offset"],
        p["focal_length"], Gf.Range1f(*p["clipping_range"]),
    )
    np.testing.assert_allclose(np.asarray(p["camera_to_world"]).T, p["camera_to_world_usd"])
    m = gf.frustum.ComputeViewMatrix() * gf.frustum.ComputeProjectionMatrix()
    X = np.random.default_rng(6).normal(scale=60.0, size=(25, 3))
    ndc = np.array([m.Transform(Gf.Vec3d(*x)) for x in X])
    u = (ndc[:, 0] + 1) / 2 * cam.width - 0.5
    v = (1 - ndc[:, 1]) / 2 * cam.height - 0.5
    uv, _ = cam.project(X)
    np.testing.assert_allclose(np.c_[u, v], uv, atol=1e-3)  # Gf stores apertures as float32


def test_head_depth_buffer_weak_sphere_matches_analytic():
    verts, faces = uv_sphere(100.0, n_lat=40, n_lon=80)
    cam = weak_camera(s=2.0, tu=320, tv=240, size=(640, 480))
    z = head_depth_buffer(cam, verts, faces)
    assert z.shape == (480, 640) and z.dtype == np.float32
    vv, uu = np.mgrid[0:480, 0:640]
    r = np.hypot(uu - 320, vv - 240) / 2.0  # mm from the axis
    inner, outer = r < 97.0, r > 100.5
    truth = 1000.0 - np.sqrt(np.maximum(100.0**2 - r**2, 0))
    assert np.all(np.isfinite(z[inner]))  # no cracks
    assert np.all(np.isinf(z[outer]))
    assert np.abs(z - truth)[inner].max() < 1.5  # faceting of a 40x80 sphere
    # the winding does not matter (no culling)
    np.testing.assert_array_equal(head_depth_buffer(cam, verts, faces[:, ::-1]), z)


def test_head_depth_buffer_pinhole_sphere_matches_ray_cast():
    verts, faces = uv_sphere(100.0, n_lat=40, n_lon=80)
    cam = pinhole_camera(t=(0.0, 0.0, 600.0))
    z = head_depth_buffer(cam, verts, faces)
    vv, uu = np.mgrid[0:480, 0:640]
    ray = np.stack([(uu - 330) / 1300.0, (vv - 230) / 1250.0, np.ones_like(uu, float)], -1)
    # |s ray - c|^2 = r^2 with c = (0, 0, 600) in the camera frame; depth = s (ray z = 1)
    a = np.sum(ray**2, -1)
    b = -2 * 600.0 * ray[..., 2]
    disc = b**2 - 4 * a * (600.0**2 - 100.0**2)
    hit = disc > 0.03 * disc.max()
    truth = (-b - np.sqrt(np.maximum(disc, 0))) / (2 * a)
    assert np.all(np.isfinite(z[hit]))
    assert np.all(np.isinf(z[disc < 0]))
    assert np.abs(z - truth)[hit].max() < 2.0


def test_visible_points_front_back_and_outside():
    verts, faces = uv_sphere(100.0, n_lat=40, n_lon=80)
    cam = weak_camera(yaw=40, s=2.0, tu=320, tv=240, size=(640, 480))
    zbuf = head_depth_buffer(cam, verts, faces)
    rng = np.random.default_rng(7)
    dirs = rng.normal(size=(500, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    pts = 100.0 * dirs
    facing = dirs @ cam.view_direction
    vis = visible_points(cam, pts, zbuf, eps=2.0)
    assert np.all(vis[facing > 0.2]) and not np.any(vis[facing < -0.2])
    # a point floating in front of the sphere is visible, one far outside the image is not
    assert visible_points(cam, cam.view_direction * 150.0, zbuf)
    assert not visible_points(cam, [5000.0, 0.0, 0.0], zbuf)
    with pytest.raises(ValueError):
        visible_points(cam, pts, zbuf[:10])


def test_project_mesh_outline_of_sphere_is_its_circle():
    verts, faces = uv_sphere(100.0, n_lat=40, n_lon=80)
    cam = weak_camera(yaw=10, pitch=20, s=2.0, tu=320, tv=240, size=(640, 480))
    lines = project_mesh_outline(cam, verts, faces)
    assert len(lines) == 1
    loop = lines[0]
    np.testing.assert_allclose(loop[0], loop[-1])  # closed
    r = np.hypot(loop[:, 0] - 320, loop[:, 1] - 240)
    assert r.min() > 190.0 and r.max() <= 200.0 + 1e-6
    ang = np.sort(np.arctan2(loop[:, 1] - 240, loop[:, 0] - 320))
    assert np.max(np.diff(ang)) < 0.3  # goes all the way round
