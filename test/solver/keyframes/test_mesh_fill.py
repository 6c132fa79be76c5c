"""Mesh -> exactly N keyframe particles, inside the mesh; open and empty meshes."""
import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from solver.keyframes.keyframe import KeyframeError
from solver.keyframes.mesh_files import load_mesh
from solver.keyframes.mesh_fill import NARROW, SURPLUS, fill, inside, sample_exact, winding_numbers

MESHES = ['config/meshes/star.stl', 'config/meshes/torus.stl', 'config/meshes/capsule.stl']


def numpy_winding(points, mesh):
    """Solid angle sum, one triangle at a time, in plain numpy."""
    total = np.zeros(len(points))
    for tri in mesh.triangles:
        a, b, c = (tri[None, :, :] - points[:, None, :]).transpose(1, 0, 2)
        la, lb, lc = (np.linalg.norm(v, axis=1) for v in (a, b, c))
        det = np.einsum('ij,ij->i', a, np.cross(b, c))
        div = la * lb * lc + np.einsum('ij,ij->i', a, b) * lc + np.einsum('ij,ij->i', a, c) * lb \
            + np.einsum('ij,ij->i', b, c) * la
        total += 2 * np.arctan2(det, div)
    return total / (4 * np.pi)


def test_winding_number_kernel_matches_numpy_and_is_one_inside_zero_outside(rng):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
    pts = rng.uniform(-1.5, 1.5, size=(300, 3))
    got = winding_numbers(pts, mesh.vertices, mesh.faces.astype(np.int64))
    assert np.allclose(got, numpy_winding(pts, mesh), atol=1e-9)
    r = np.linalg.norm(pts, axis=1)
    assert np.allclose(got[r < 0.9], 1.0, atol=1e-6) and np.allclose(got[r > 1.1], 0.0, atol=1e-6)


@pytest.mark.parametrize('path', MESHES)
@pytest.mark.parametrize('count', [1000, 4321])
def test_sampling_yields_exactly_n_points_all_inside_the_mesh(path, count):
    mesh = load_mesh(path)
    pts, spacing = sample_exact(mesh, count)
    assert pts.shape == (count, 3)
    gaps = cKDTree(pts).query(pts, k=2)[0][:, 1]
    assert np.allclose(gaps, spacing, rtol=1e-6)  # distinct lattice sites, each with a neighbour one spacing away
    w = winding_numbers(pts, mesh.vertices, mesh.faces.astype(np.int64))  # independent of embree
    assert (w > 0.5).all()
    # and evenly spread: the fill's volume matches the mesh's (a coarse lattice
    # under-fills the star's thin points: 12% at 1,000 particles, 5% at 4,321)
    assert count * spacing ** 3 == pytest.approx(mesh.volume, rel=0.15 if count < 2000 else 0.08)


@pytest.mark.parametrize('path', MESHES + ['config/meshes/letter_e.stl'])
@pytest.mark.parametrize('count', [1000, 10059])
def test_the_spacing_search_takes_few_fills_and_ends_near_the_largest_spacing_that_holds_count(path, count):
    """Each fill is a full inside test of its lattice (the old bisection took 17): the search stops once a
    fill holds count with at most SURPLUS over it to trim, or where the count jumps over that band (a
    lattice layer entering at once) within NARROW of the spacing."""
    mesh = load_mesh(path)
    mesh.apply_scale((count * 1e-6 / mesh.volume) ** (1 / 3))  # the default's 1 cm spacing
    fills = []
    pts, spacing = sample_exact(mesh, count, advance=fills.append)
    assert len(fills) <= 10 and len(pts) == count
    held = len(fill(mesh, spacing))
    assert held >= count
    assert held <= count + SURPLUS * count or len(fill(mesh, spacing * (1 + 2 * NARROW))) < count


def test_open_mesh_is_filled_by_winding_numbers_without_leaking():
    closed = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    open_box = closed.copy()
    open_box.update_faces(np.arange(len(open_box.faces) - 1))  # one triangle missing: a hole
    assert not open_box.is_watertight
    axis = np.arange(-0.075, 0.08, 0.01)  # no point on a face
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing='ij'), -1).reshape(-1, 3)
    assert np.array_equal(inside(open_box, grid), inside(closed, grid))
    pts, _ = sample_exact(open_box, 500)
    assert len(pts) == 500 and np.abs(pts).max() < 0.05


def test_a_surface_with_nothing_inside_is_refused():
    flat = trimesh.Trimesh(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]], faces=[[0, 1, 2]])
    with pytest.raises(KeyframeError, match='no volume'):
        sample_exact(flat, 100)


def test_bad_files_are_clear_errors(tmp_path):
    with pytest.raises(KeyframeError, match='does not exist'):
        load_mesh(str(tmp_path / 'nope.stl'))
    txt = tmp_path / 'shape.txt'
    txt.write_text('hello')
    with pytest.raises(KeyframeError, match='unsupported format .txt'):
        load_mesh(str(txt))
    empty = tmp_path / 'empty.stl'
    empty.write_bytes(b'')
    with pytest.raises(KeyframeError, match='empty.stl'):
        load_mesh(str(empty))
    with pytest.raises(KeyframeError, match='over the limit'):
        load_mesh(MESHES[1], max_faces=100)
