"""The depth camera against trimesh's ray cast (embree finds the triangle, the hit is a float64 ray-plane
intersection), its frames and bounds, back-projection, and the sensor noise against its model."""
import math

import numpy as np
import pytest
import trimesh

from solver.colliders.motion import multiply
from solver.rotation import rotation_matrix
from solver.surface import camera
from solver.surface.camera import (CameraError, Noise, add_noise, check_intrinsics, check_pose, look_at,
                                   points_in_camera, render_depth)

INTR = check_intrinsics(160, 120, 150.0, 150.0, 79.5, 59.5)
TOL = 1e-5  # m: the issue asks for 1 mm; float32 storage rounds a depth of 0.5 m by 3e-8
JUMP = 0.01  # m: neighbours further apart in depth than this are across a silhouette


def trimesh_depth(mesh, position, orientation, intr):
    """The optical z of trimesh's first hit along every pixel's ray (NaN: none), rays as ROS has them."""
    rot = rotation_matrix(orientation)
    v, u = np.mgrid[0:intr.height, 0:intr.width]
    d = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones(u.shape)], axis=-1).reshape(-1, 3)
    loc, ray, _ = mesh.ray.intersects_location(np.tile(position, (len(d), 1)), d @ rot.T, multiple_hits=False)
    depth = np.full(len(d), np.nan)
    depth[ray] = (loc - position) @ rot[:, 2]
    return depth.reshape(intr.height, intr.width)


def at_an_edge(depth):
    """Pixels with a 4-neighbour that is a miss where they hit (or the other way) or more than JUMP nearer or
    further: where a ray can graze a silhouette, and two exact casts may disagree by a rounding."""
    pad = np.pad(depth, 1, constant_values=np.nan)
    centre = pad[1:-1, 1:-1]
    edge = np.zeros(depth.shape, bool)
    for other in (pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]):
        edge |= (np.isfinite(centre) != np.isfinite(other)) | (np.abs(centre - other) > JUMP)
    return edge


def turned_pose(target):
    """A camera 0.5 m from target, off every axis, aimed a little beside it and rolled by 25 degrees."""
    position = target + np.array([-0.3, 0.32, 0.22])
    roll = np.array([math.cos(0.5 * math.radians(25)), 0.0, 0.0, math.sin(0.5 * math.radians(25))])
    return position, multiply(look_at(position, target + [0.02, -0.01, 0.015]), roll)


TARGET = np.array([0.3, -0.2, 0.4])


def sphere():
    return trimesh.creation.icosphere(subdivisions=3, radius=0.1).apply_translation(TARGET)


def box():
    turn = trimesh.transformations.euler_matrix(0.3, -0.5, 0.8)
    b = trimesh.creation.box(extents=[0.2, 0.12, 0.08], transform=turn)
    return b.apply_translation(TARGET)


def two_spheres():
    """A sphere at the target and a smaller one between it and the camera, hiding part of it."""
    position, _ = turned_pose(TARGET)
    front = trimesh.creation.icosphere(subdivisions=3, radius=0.06)
    front.apply_translation(TARGET + 0.4 * (position - TARGET) + [0.05, 0.03, -0.04])
    return trimesh.util.concatenate([sphere(), front])


@pytest.mark.parametrize('make', [sphere, box, two_spheres])
def test_depth_matches_trimesh_ray_cast(make):
    mesh = make()
    position, orientation = turned_pose(TARGET)
    want = trimesh_depth(mesh, position, orientation, INTR)
    got = render_depth(mesh.vertices, mesh.faces, position, orientation, INTR)
    assert got.dtype == np.float32 and got.shape == (INTR.height, INTR.width)
    hits = np.isfinite(want)
    assert 1500 < hits.sum() < 0.5 * hits.size  # the mesh fills part of the image, not all of it
    assert INTR.near < np.nanmin(want) and np.nanmax(want) < INTR.far  # near and far cut nothing here
    assert not hits[[0, -1], :].any() and not hits[:, [0, -1]].any()  # all of it in view
    edge = at_an_edge(want)
    inner = ~edge
    assert (np.isfinite(got[inner]) == hits[inner]).all()  # no hole, no stray hit inside or outside
    both = np.isfinite(got) & hits
    assert np.abs(got[inner & both] - want[inner & both]).max() < TOL
    # On the silhouette a ray grazes the mesh: a rounding puts it on either side, in front of a miss or of the
    # surface behind. Such pixels are few (here none to a few of about 300 on a silhouette).
    differ = (np.isfinite(got) != hits) | (np.abs(got - want) > TOL)
    assert differ[edge].sum() <= 0.01 * hits.sum()


def test_the_front_sphere_hides_part_of_the_back_one():
    """The two-sphere case is an occlusion: the back sphere is seen around the front one, and is hidden by it."""
    position, orientation = turned_pose(TARGET)
    both = render_depth(two_spheres().vertices, two_spheres().faces, position, orientation, INTR)
    back = render_depth(sphere().vertices, sphere().faces, position, orientation, INTR)
    assert (both < back - 0.1).sum() > 300 and (both == back).sum() > 1000


def test_a_camera_inside_a_closed_mesh_sees_it_at_every_pixel():
    """No cracks between triangles: from its centre a sphere's inside covers a wide view at every pixel, at
    the depth of its (inscribed) faces."""
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    wide = check_intrinsics(160, 120, 60.0, 60.0, 79.5, 59.5)
    q = np.array([0.8, 0.3, -0.4, 0.33]) / np.linalg.norm([0.8, 0.3, -0.4, 0.33])
    depth = render_depth(mesh.vertices, mesh.faces, np.zeros(3), q, wide)
    assert np.isfinite(depth).all()
    distance = np.linalg.norm(points_in_camera(depth, wide), axis=1)
    assert 0.995 < distance.min() and distance.max() <= 1.0 + 1e-6


def test_both_faces_render_alike():
    mesh = sphere()
    position, orientation = turned_pose(TARGET)
    flipped = render_depth(mesh.vertices, mesh.faces[:, ::-1], position, orientation, INTR)
    assert np.array_equal(flipped, render_depth(mesh.vertices, mesh.faces, position, orientation, INTR),
                          equal_nan=True)


def test_the_image_does_not_depend_on_the_band_count():
    mesh = two_spheres()
    position, orientation = turned_pose(TARGET)
    images = []
    for bands in (1, 3, 7):
        depth = np.empty((INTR.height, INTR.width), np.float32)
        camera._render(mesh.vertices, mesh.faces, rotation_matrix(orientation), position, INTR.fx, INTR.fy,
                       INTR.cx, INTR.cy, INTR.near, INTR.far, bands, depth)
        images.append(depth)
    assert np.isfinite(images[0]).sum() > 1500
    assert all(np.array_equal(images[0], other, equal_nan=True) for other in images[1:])


def square(centre, normal, half):
    """Two triangles: a square of half-side `half` about centre, facing normal."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(normal, [0.3, 0.5, 0.7])
    a /= np.linalg.norm(a)
    b = np.cross(normal, a)
    corners = np.asarray(centre, float) + half * np.array([a + b, a - b, -a - b, -a + b])
    return corners, np.array([[0, 1, 2], [0, 2, 3]])


def test_the_optical_frame_and_pixel_centres_are_ros_ones():
    """At the identity pose the optical frame is the world's: a patch about (0.2, 0.1, 1) m lies right of
    and below the image centre, centred on the pixel (fx 0.2 + cx, fy 0.1 + cy): integer pixels are centres."""
    intr = check_intrinsics(320, 240, 200.0, 200.0, 150.0, 110.0)
    h = 0.0205  # 4.1 pixels: the patch covers 9 x 9 pixel centres, none near its edges
    vertices = np.array([[0.2 - h, 0.1 - h, 1], [0.2 + h, 0.1 - h, 1], [0.2 + h, 0.1 + h, 1], [0.2 - h, 0.1 + h, 1]])
    depth = render_depth(vertices, [[0, 1, 2], [0, 2, 3]], np.zeros(3), [1, 0, 0, 0], intr)
    v, u = np.nonzero(np.isfinite(depth))
    assert len(u) == 81 and set(u) == set(range(186, 195)) and set(v) == set(range(126, 135))
    assert np.allclose(depth[v, u], 1.0)


@pytest.mark.parametrize('position,target,up', [([0, 0, 1], [0.4, 0.3, 0], [0, 0, 1]),
                                                ([1, -2, 0.5], [0, 0, 0.7], [0, 0, 1]),
                                                ([0.1, 0.2, 0.3], [0.1, 0.2, -0.9], [0, 1, 0])],
                         ids=['down', 'sideways', 'straight-down'])
def test_look_at_sees_its_target_at_the_image_centre(position, target, up):
    intr = check_intrinsics(161, 121, 140.0, 140.0, 80.0, 60.0)
    position, target, up = np.array(position, float), np.array(target, float), np.array(up, float)
    q = look_at(position, target, up)
    rot = rotation_matrix(q)
    assert np.allclose(rot[:, 2], (target - position) / np.linalg.norm(target - position))  # +z forward
    assert abs(rot[:, 0] @ up) < 1e-12 and rot[:, 1] @ up < 0  # level, and up is up in the image (-y)
    vertices, faces = square(target, [0.2, -0.5, 1.0], 0.1)  # tilted to the view: only the centre is at distance
    depth = render_depth(vertices, faces, position, q, intr)
    assert depth[60, 80] == pytest.approx(np.linalg.norm(target - position), abs=1e-6)
    assert np.nanstd(depth) > 0.005


def floor():
    """A 20 m square floor at z = 0: seen from 0.5 m above, it reaches behind the camera and beyond far."""
    return square([0.0, 0.0, 0.0], [0, 0, 1], 10.0)


def test_near_and_far_leave_nan_and_the_rest_is_exact():
    intr = check_intrinsics(160, 120, 100.0, 100.0, 79.5, 59.5, near=0.8, far=2.0)
    position = np.array([0.0, 0.0, 0.5])
    q = look_at(position, [2.0, 0.5, 0.0])
    vertices, faces = floor()
    rot = rotation_matrix(q)
    assert ((vertices - position) @ rot[:, 2] < 0).any()  # a corner is behind the camera
    got = render_depth(vertices, faces, position, q, intr)
    want = trimesh_depth(trimesh.Trimesh(vertices, faces), position, q, intr)
    inside = (want > intr.near + 1e-6) & (want < intr.far - 1e-6)
    outside = (want < intr.near - 1e-6) | (want > intr.far + 1e-6)
    assert inside.sum() > 2000 and (want < intr.near - 1e-6).sum() > 500 and (want > intr.far + 1e-6).sum() > 500
    assert np.abs(got[inside] - want[inside]).max() < TOL
    assert np.isnan(got[outside]).all() and np.isnan(got[np.isnan(want)]).all()  # above the horizon too


def test_an_empty_mesh_is_all_nan_and_depth_out_is_written_in_place():
    out = np.full((INTR.height, INTR.width), 7.0, np.float32)
    position, orientation = turned_pose(TARGET)
    assert render_depth(np.zeros((0, 3)), np.zeros((0, 3), np.int64), position, orientation, INTR, out) is out
    assert np.isnan(out).all()
    mesh = sphere()
    render_depth(mesh.vertices, mesh.faces, position, orientation, INTR, depth_out=out)
    assert np.isfinite(out).sum() > 1500
    with pytest.raises(CameraError, match='depth_out'):
        render_depth(mesh.vertices, mesh.faces, position, orientation, INTR, np.zeros((120, 160)))
    with pytest.raises(ValueError, match='outside 0..'):
        render_depth(mesh.vertices, mesh.faces + 1, position, orientation, INTR)


def test_points_in_camera_lie_on_the_plane_they_came_from():
    intr = check_intrinsics(160, 120, 120.0, 130.0, 75.0, 62.0)
    centre, normal = np.array([0.5, 0.2, 1.5]), np.array([0.3, -0.4, 1.0]) / np.linalg.norm([0.3, -0.4, 1.0])
    vertices, faces = square(centre, normal, 0.6)
    position = np.array([0.1, -0.1, 0.2])
    q = look_at(position, centre + [0.1, 0.05, 0.0])
    depth = render_depth(vertices, faces, position, q, intr)
    points = points_in_camera(depth, intr)
    assert points.dtype == np.float32 and len(points) == np.isfinite(depth).sum() > 5000
    world = position + points.astype(np.float64) @ rotation_matrix(q).T
    assert np.abs((world - centre) @ normal).max() < 1e-5  # float32 points at about 1.5 m round by 1e-7
    v, u = np.nonzero(np.isfinite(depth))  # and each projects back to its own pixel
    x, y, z = points.astype(np.float64).T
    assert np.abs(intr.fx * x / z + intr.cx - u).max() < 1e-3 and np.abs(intr.fy * y / z + intr.cy - v).max() < 1e-3


def wall(z, intr):
    """The depth image of a wall facing the camera at distance z, filling the view."""
    vertices, faces = square([0.0, 0.0, z], [0, 0, 1], 5.0 * z)
    return render_depth(vertices, faces, np.zeros(3), [1, 0, 0, 0], intr)


WIDE = check_intrinsics(400, 250, 200.0, 200.0, 199.5, 124.5)


def test_no_noise_leaves_the_image_and_the_generator_as_they_were():
    depth = wall(1.0, WIDE)
    depth[::7, ::3] = np.nan
    before, rng = depth.copy(), np.random.default_rng(1)
    state = rng.bit_generator.state
    add_noise(depth, Noise(seed=4), rng)
    assert depth.tobytes() == before.tobytes() and rng.bit_generator.state == state


@pytest.mark.parametrize('z', [1.0, 2.0])
def test_the_noise_has_the_standard_deviation_of_its_model(z):
    depth = wall(z, WIDE)
    clean = depth.copy()
    assert np.isfinite(clean).all() and np.allclose(clean, z)
    noise = Noise(sigma=0.002, per_metre2=0.004)
    add_noise(depth, noise, np.random.default_rng(noise.seed))
    error = (depth.astype(np.float64) - clean).ravel()
    want = noise.sigma + noise.per_metre2 * z * z
    assert error.std() == pytest.approx(want, rel=0.05)  # 100k samples: the estimate is within 0.3%
    assert abs(error.mean()) < 0.05 * want


def test_dropout_takes_its_share_of_the_hits_and_nan_stays_nan():
    depth = wall(1.5, WIDE)
    depth[:, :40] = np.nan  # a tenth of the image missed
    before = depth.copy()
    add_noise(depth, Noise(dropout=0.3), np.random.default_rng(0))
    hit = np.isfinite(before)
    assert np.isnan(depth[~hit]).all()
    dropped = np.isnan(depth[hit]).mean()
    assert abs(dropped - 0.3) < 0.01  # 90k pixels: the share is within 0.0015 (one standard deviation)
    kept = np.isfinite(depth)
    assert (depth[kept] == before[kept]).all()  # no normal part asked for


def test_the_same_seed_gives_the_same_noise():
    noise = Noise(sigma=0.001, per_metre2=0.002, dropout=0.1, seed=9)
    images = []
    for seed in (noise.seed, noise.seed, noise.seed + 1):
        depth = wall(1.0, INTR)
        add_noise(depth, noise, np.random.default_rng(seed))
        images.append(depth.tobytes())
    assert images[0] == images[1] != images[2]


GOOD = dict(width=160, height=120, fx=150.0, fy=150.0, cx=79.5, cy=59.5, near=0.05, far=10.0)


@pytest.mark.parametrize('change,key,way_out', [
    (dict(fx=0.0), 'fx', 'focal length in pixels'),
    (dict(fy=-1.0), 'fy', 'focal length in pixels'),
    (dict(fx=math.inf), 'fx', 'finite number > 0'),
    (dict(width=0), 'width', 'set width to the image width'),
    (dict(height=119.5), 'height', 'whole number of pixels'),
    (dict(width=100000, height=100000), 'width x height', 'a huge image'),
    (dict(cx=math.nan), 'cx', '(width - 1) / 2'),
    (dict(near=0.0), 'near', 'set near to'),
    (dict(far=0.01), 'far', 'beyond near'),
    (dict(far=math.inf), 'far', 'finite distance'),
], ids=['fx=0', 'fy<0', 'fx=inf', 'width=0', 'height=119.5', 'huge', 'cx=nan', 'near=0', 'far<near', 'far=inf'])
def test_bad_intrinsics_are_refused_with_the_key_and_the_way_out(change, key, way_out):
    with pytest.raises(CameraError) as err:
        check_intrinsics(**{**GOOD, **change})
    assert str(err.value).startswith(key) and way_out in str(err.value)


@pytest.mark.parametrize('call,key,way_out', [
    (lambda: check_pose([math.nan, 0, 0], [1, 0, 0, 0]), 'position', "give the camera's position"),
    (lambda: check_pose([0, 0], [1, 0, 0, 0]), 'position', 'three finite numbers'),
    (lambda: check_pose([0, 0, 0], [0, 0, 0, 0]), 'orientation', 'give a unit quaternion'),
    (lambda: check_pose([0, 0, 0], [1.01, 0, 0, 0]), 'orientation', 'normalise it'),
    (lambda: check_pose([0, 0, 0], [1, 0, math.inf, 0]), 'orientation', 'four finite numbers'),
    (lambda: look_at([1, 2, 3], [1, 2, 3]), 'target', 'give a target'),
    (lambda: look_at([0, 0, 1], [0, 0, 0]), 'up', 'give another up'),
    (lambda: Noise(dropout=1.5), 'dropout', 'in [0, 1]'),
    (lambda: Noise(sigma=-0.001), 'sigma', '>= 0'),
], ids=['position-nan', 'position-2d', 'orientation-zero', 'orientation-not-unit', 'orientation-inf',
        'target-is-position', 'view-parallel-to-up', 'dropout>1', 'sigma<0'])
def test_bad_poses_and_noise_are_refused_with_the_key_and_the_way_out(call, key, way_out):
    with pytest.raises(CameraError) as err:
        call()
    assert str(err.value).startswith(key) and way_out in str(err.value)


def test_good_settings_are_taken_as_users_give_them():
    intr = check_intrinsics(640.0, 480, 500, 500, 319.5, 239.5)
    assert intr.width == 640 and isinstance(intr.width, int) and isinstance(intr.fx, float)
    p, q = check_pose((1, 2, 3), [1.0005, 0, 0, 0])  # within 1e-3 of unit: normalised
    assert p.dtype == np.float64 and np.array_equal(q, [1.0, 0, 0, 0])
    with pytest.raises(CameraError, match='width'):
        camera.Intrinsics(640.0, 480, 500.0, 500.0, 319.5, 239.5)  # made directly, it is checked too
