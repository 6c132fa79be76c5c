"""The mesh SDF: exact point-triangle distances, signed by winding number, on a grid;
trilinear sampling and its normal; each kernel against plain numpy or analytic shapes."""
import tracemalloc

import numpy as np
import pytest
import trimesh
from numba import njit
from scipy.interpolate import RegularGridInterpolator

from solver.colliders.sdf import build, point_triangle_distance2, sample

FLOAT32 = 1e-6  # node values are float32: distances under 1 m round by < 1e-7


def numpy_triangle_distance(points, a, b, c):
    """Distance from each point to triangle abc: the nearest of its three edges and, when the
    point projects inside it, its plane."""
    def segment(u, v):
        e = v - u
        t = np.clip((points - u) @ e / e.dot(e), 0, 1) if e.dot(e) > 0 else np.zeros(len(points))
        return np.linalg.norm(points - u - t[:, None] * e, axis=1)
    best = np.minimum(np.minimum(segment(a, b), segment(b, c)), segment(c, a))
    n = np.cross(b - a, c - a)
    if n.dot(n) > 0:
        n = n / np.linalg.norm(n)
        h = (points - a) @ n
        q = points - h[:, None] * n
        inside = np.all([np.cross(v - u, q - u) @ n >= 0 for u, v in ((a, b), (b, c), (c, a))], axis=0)
        best = np.where(inside, np.minimum(best, np.abs(h)), best)
    return best


def kernel_distance(points, a, b, c):
    tri = np.array([[a, b, c]], dtype=np.float64)
    return np.sqrt([point_triangle_distance2(tri, 0, *p) for p in points])


def box_sdf(points, half):
    q = np.abs(points) - half
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


@njit
def sample_all(values, origin, inv_cell, points):
    """sample() called from inside another kernel, as a collider will."""
    out = np.empty((points.shape[0], 4))
    for p in range(points.shape[0]):
        out[p, 0], out[p, 1], out[p, 2], out[p, 3] = sample(values, origin, inv_cell,
                                                            points[p, 0], points[p, 1], points[p, 2])
    return out


def sampled(sdf, points):
    return sample_all(sdf.values, sdf.origin, 1.0 / sdf.cell, np.ascontiguousarray(points, dtype=np.float64))


def nodes(sdf):
    axes = [sdf.origin[a] + sdf.cell * np.arange(sdf.values.shape[a]) for a in range(3)]
    return np.stack(np.meshgrid(*axes, indexing='ij'), axis=-1).reshape(-1, 3)


BOX_HALF = np.array([0.1, 0.06, 0.04])


@pytest.fixture(scope='module')
def box_sdf_grid():
    box = trimesh.creation.box(extents=2 * BOX_HALF)
    return build(box.vertices, box.faces, cell=0.01, margin=0.02)


# --- point-triangle distance -------------------------------------------------------------------

def test_triangle_distance_matches_numpy_on_random_points_and_triangles(rng):
    for _ in range(50):
        a, b, c = rng.normal(size=(3, 3))
        points = rng.normal(scale=2.0, size=(200, 3))
        assert np.allclose(kernel_distance(points, a, b, c), numpy_triangle_distance(points, a, b, c),
                           rtol=0, atol=1e-12)


def test_triangle_distance_in_each_voronoi_region(rng):
    for _ in range(50):
        a, b, c = rng.normal(size=(3, 3))
        n = np.cross(b - a, c - a)
        n /= np.linalg.norm(n)
        h = rng.uniform(-1, 1)
        # face: over an interior point
        w = rng.dirichlet([1, 1, 1])
        p = w @ np.array([a, b, c]) + h * n
        assert kernel_distance([p], a, b, c)[0] == pytest.approx(abs(h), abs=1e-12)
        for u, v, o in ((a, b, c), (b, c, a), (c, a, b)):
            # edge uv: beyond it, in the plane away from o, over a point inside the edge
            e = (v - u) / np.linalg.norm(v - u)
            out = np.cross(e, n) * np.sign(np.cross(e, n).dot(u - o))
            s = rng.uniform(0.01, 1)
            p = u + rng.uniform(0.05, 0.95) * (v - u) + s * out + h * n
            assert kernel_distance([p], a, b, c)[0] == pytest.approx(np.hypot(s, h), abs=1e-12)
            # vertex u: inside the cone of directions making obtuse angles with both its edges
            away = -((v - u) / np.linalg.norm(v - u) + (o - u) / np.linalg.norm(o - u))
            p = u + rng.uniform(0.01, 1) * away / np.linalg.norm(away) + h * n
            assert kernel_distance([p], a, b, c)[0] == pytest.approx(np.linalg.norm(p - u), abs=1e-12)


def test_triangle_distance_of_degenerate_triangles_is_that_of_their_edges(rng):
    a, c = rng.normal(size=(2, 3))
    points = rng.normal(size=(300, 3))
    for tri in ((a, a, c), (a, c, a), (c, a, a), (a, 0.3 * a + 0.7 * c, c), (a, a, a)):
        assert np.allclose(kernel_distance(points, *tri), numpy_triangle_distance(points, *tri), rtol=0, atol=1e-12)


@pytest.mark.parametrize('thin', [1e-2, 1e-4, 1e-5, 1e-8, 1e-10])
def test_triangle_distance_of_slivers(rng, thin):
    """Thinner than 1e-6 rad, a triangle is taken as its edges: off by at most its height."""
    for _ in range(20):
        a, c, e = rng.normal(size=(3, 3))
        side = np.cross(c - a, e)
        height = thin * np.linalg.norm(c - a)
        b = a + rng.uniform(0.1, 0.9) * (c - a) + height * side / np.linalg.norm(side)
        points = a + rng.uniform(-0.2, 1.2, size=(300, 1)) * (c - a) + rng.normal(scale=0.01, size=(300, 3))
        tolerance = 1e-12 + (height if thin < 1e-6 else 0)
        assert np.allclose(kernel_distance(points, a, b, c), numpy_triangle_distance(points, a, b, c),
                           rtol=0, atol=tolerance)


# --- build ---------------------------------------------------------------------------------------

def test_build_finds_the_nearest_face_of_a_triangle_soup(rng):
    soup = rng.uniform(-0.1, 0.1, size=(40, 3))
    faces = rng.integers(0, 40, size=(30, 3))
    sdf = build(soup, faces, cell=0.02, margin=0.03)
    pts = nodes(sdf)
    brute = np.min([numpy_triangle_distance(pts, *soup[f]) for f in faces], axis=0)
    assert np.allclose(np.abs(sdf.values.ravel()), brute, rtol=1e-6, atol=FLOAT32)


def test_box_nodes_hold_the_exact_box_sdf(box_sdf_grid):
    sdf = box_sdf_grid
    assert sdf.values.dtype == np.float32 and sdf.values.flags.c_contiguous
    assert np.abs(sdf.values.ravel() - box_sdf(nodes(sdf), BOX_HALF)).max() < FLOAT32
    assert (sdf.values < 0).any() and (sdf.values > 0).any()


def test_grid_covers_the_box_grown_by_margin_and_radius_is_the_farthest_vertex(box_sdf_grid):
    lo, hi = box_sdf_grid.extent()
    assert np.allclose(lo, -BOX_HALF - 0.02) and (hi >= BOX_HALF + 0.02 - 1e-12).all() and (hi < BOX_HALF + 0.03).all()
    assert box_sdf_grid.radius == pytest.approx(np.linalg.norm(BOX_HALF), rel=1e-12)
    shifted = build(np.array([[1.0, 2, 3], [1.5, 2, 3], [1, 2.5, 3]]), np.array([[0, 1, 2]]), cell=0.1, margin=0)
    assert shifted.values.shape == (6, 6, 2) and shifted.radius == pytest.approx(np.sqrt(1 + 6.25 + 9))


def test_icosphere_nodes_lie_between_its_inscribed_and_circumscribed_spheres():
    """The polyhedron holds the ball of its nearest face plane and lies in the ball of its
    vertices, so its SDF lies between theirs: |p| - r <= phi <= |p| - r_in."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    r_in = np.abs(np.einsum('ij,ij->i', mesh.face_normals, mesh.triangles[:, 0])).min()
    assert 0.1 - r_in < 1e-3
    sdf = build(mesh.vertices, mesh.faces, cell=0.01, margin=0.02)
    r = np.linalg.norm(nodes(sdf), axis=1)
    phi = sdf.values.ravel()
    assert (phi >= r - 0.1 - FLOAT32).all() and (phi <= r - r_in + FLOAT32).all()


def test_a_mesh_with_a_small_hole_is_still_negative_inside():
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    mesh.update_faces(mesh.triangles_center[:, 2] < 0.095)  # a cap of radius ~3 cm removed
    assert not mesh.is_watertight
    sdf = build(mesh.vertices, mesh.faces, cell=0.01, margin=0.02)
    r = np.linalg.norm(nodes(sdf), axis=1)
    phi = sdf.values.ravel()
    assert (phi[r < 0.09] < 0).all() and (phi[r > 0.1] > 0).all()


def test_flipped_faces_give_the_same_field(box_sdf_grid):
    box = trimesh.creation.box(extents=2 * BOX_HALF)
    flipped = build(box.vertices, box.faces[:, ::-1], cell=0.01, margin=0.02)
    assert np.allclose(flipped.values, box_sdf_grid.values, rtol=0, atol=FLOAT32)  # nodes on faces: 0 or 7e-18
    assert np.array_equal(np.sign(flipped.values)[np.abs(flipped.values) > FLOAT32],
                          np.sign(box_sdf_grid.values)[np.abs(flipped.values) > FLOAT32])


def test_too_many_nodes_is_refused_before_allocating():
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=r'1000300030001 nodes.*limit of 1000.*coarser cell, or a smaller mesh'):
            build(box.vertices, box.faces, cell=1e-4, margin=0, max_points=1000)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 1_000_000
    count = 11 * 11 * 11  # cell 0.1 over 1 m: 11 nodes a side
    assert build(box.vertices, box.faces, cell=0.1, margin=0, max_points=count).values.size == count
    with pytest.raises(ValueError, match=str(count)):
        build(box.vertices, box.faces, cell=0.1, margin=0, max_points=count - 1)


@pytest.mark.parametrize('cell, margin', [(0, 0.1), (-0.1, 0.1), (np.nan, 0.1), (0.1, -0.01), (0.1, np.inf)])
def test_bad_cell_or_margin_is_refused(cell, margin):
    box = trimesh.creation.box()
    with pytest.raises(ValueError, match='cell must be > 0'):
        build(box.vertices, box.faces, cell=cell, margin=margin)


def test_faces_out_of_range_or_empty_are_refused():
    box = trimesh.creation.box()
    with pytest.raises(ValueError, match='do not exist'):
        build(box.vertices, box.faces + 1, cell=0.1, margin=0)
    with pytest.raises(ValueError, match='non-empty'):
        build(box.vertices, np.zeros((0, 3), int), cell=0.1, margin=0)


# --- sample ----------------------------------------------------------------------------------------

def test_sample_is_the_trilinear_interpolant_and_its_normalised_gradient(box_sdf_grid, rng):
    sdf = box_sdf_grid
    lo, hi = sdf.extent()
    axes = [sdf.origin[a] + sdf.cell * np.arange(sdf.values.shape[a]) for a in range(3)]
    linear = RegularGridInterpolator(axes, sdf.values.astype(np.float64))
    # points well inside their cells (the trilinear form is smooth there), for finite differences
    cells = rng.integers(0, np.array(sdf.values.shape) - 1, size=(500, 3))
    pts = sdf.origin + sdf.cell * (cells + rng.uniform(0.1, 0.9, size=(500, 3)))
    got = sampled(sdf, pts)
    assert np.allclose(got[:, 0], linear(pts), rtol=0, atol=1e-9)
    eps = 1e-6
    grad = np.stack([(linear(pts + eps * e) - linear(pts - eps * e)) / (2 * eps) for e in np.eye(3)], axis=1)
    length = np.linalg.norm(grad, axis=1)
    sloped = length > 0.01  # all but points on the box's medial planes, where the slopes cancel
    assert sloped.mean() > 0.9
    assert np.allclose(got[sloped, 1:], grad[sloped] / length[sloped, None], rtol=0, atol=1e-6)


def test_sample_of_the_box_is_within_its_interpolation_bounds(box_sdf_grid, rng):
    """The box SDF is convex and 1-Lipschitz, so its interpolant lies in [phi, phi + sqrt(3) cell]."""
    sdf = box_sdf_grid
    lo, hi = sdf.extent()
    pts = rng.uniform(lo, hi, size=(3000, 3))
    err = sampled(sdf, pts)[:, 0] - box_sdf(pts, BOX_HALF)
    assert err.min() > -FLOAT32 and err.max() < np.sqrt(3) * sdf.cell + FLOAT32


def test_sample_is_exact_near_a_face_inside_and_outside_and_beyond_the_grid(box_sdf_grid, rng):
    """Near the +x face, away from edges by two cells, the SDF is x - 0.1, linear in every cell:
    the interpolant is exact and its normal is +x; beyond the grid, the distance added to the
    box's value keeps it exact along the face's normal."""
    sdf = box_sdf_grid
    y = rng.uniform(-0.03, 0.03, size=400)
    z = rng.uniform(-0.01, 0.01, size=400)
    x = rng.uniform(0.085, 0.5, size=400)   # inside by up to 1.5 cells, outside by up to 0.4 m (grid ends at 0.12)
    pts = np.stack([x, y, z], axis=1)
    got = sampled(sdf, pts)
    assert np.allclose(got[:, 0], x - 0.1, rtol=0, atol=FLOAT32)
    assert np.allclose(got[:, 1:], [1, 0, 0], atol=1e-5)


def test_sample_beyond_the_grid_points_away_from_it_and_is_continuous_at_its_box(box_sdf_grid, rng):
    sdf = box_sdf_grid
    lo, hi = sdf.extent()
    pts = rng.uniform(lo - 0.5, hi + 0.5, size=(3000, 3))
    pts = pts[((pts < lo) | (pts > hi)).any(axis=1)]
    clamped = np.clip(pts, lo, hi)
    gap = np.linalg.norm(pts - clamped, axis=1)
    got = sampled(sdf, pts)
    assert np.allclose(got[:, 0], sampled(sdf, clamped)[:, 0] + gap, rtol=0, atol=1e-9)
    assert np.allclose(got[:, 1:], (pts - clamped) / gap[:, None], atol=1e-9)
    assert (got[:, 0] >= gap).all()
    assert (got[:, 0] >= box_sdf(pts, BOX_HALF) - FLOAT32).all()  # convexity, then the triangle inequality
    # just across the grid's box, the value moves by no more than the step
    step = 1e-7
    direction = (pts - clamped) / gap[:, None]
    jump = np.abs(sampled(sdf, clamped + step * direction)[:, 0] - sampled(sdf, clamped - step * direction)[:, 0])
    assert jump.max() < 4 * step


def test_sample_near_a_sphere_errs_by_cell_squared_times_curvature(rng):
    """The nodes lie within the icosphere's polyhedral gap of |p| - r; the interpolant of
    |p| adds at most (cell^2 / 8) x (sum of its second derivatives <= 3 / rho) over the cell."""
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.1)
    r_in = np.abs(np.einsum('ij,ij->i', mesh.face_normals, mesh.triangles[:, 0])).min()
    cell = 0.01
    sdf = build(mesh.vertices, mesh.faces, cell=cell, margin=0.02)
    direction = rng.normal(size=(3000, 3))
    pts = direction / np.linalg.norm(direction, axis=1)[:, None] * rng.uniform(0.06, 0.12, size=(3000, 1))
    r = np.linalg.norm(pts, axis=1)
    rho = r - np.sqrt(3) * cell
    phi, normal = sampled(sdf, pts)[:, 0], sampled(sdf, pts)[:, 1:]
    assert (phi >= r - 0.1 - FLOAT32).all()
    assert (phi <= r - r_in + 3 * cell ** 2 / (8 * rho) + FLOAT32).all()
    cos = np.einsum('ij,ij->i', normal, pts / r[:, None])
    assert cos.min() > 0.95  # the normal points out of the sphere


def test_sample_of_a_flat_cell_falls_back_to_central_differences_then_to_z():
    values = np.zeros((4, 4, 4), np.float32)
    values[3] = 1.0  # flat in every cell below x = 2, sloped along x at node 2
    origin = np.zeros(3)
    phi, n0, n1, n2 = sample(values, origin, 1.0, 1.9, 1.2, 1.2)   # nearest node (2, 1, 1)
    assert (phi, n0, n1, n2) == (0.0, 1.0, 0.0, 0.0)
    assert sample(values, origin, 1.0, 0.5, 0.5, 0.5) == (0.0, 0.0, 0.0, 1.0)


def test_sample_allocates_nothing(box_sdf_grid):
    fresh = njit(sample.py_func)  # not from the cache: cached code has no IR to inspect
    fresh(box_sdf_grid.values, box_sdf_grid.origin, 100.0, 0.0, 0.0, 0.0)
    (ir,) = fresh.inspect_llvm().values()
    assert 'define' in ir and 'NRT_MemInfo_alloc' not in ir and 'NRT_Allocate' not in ir
