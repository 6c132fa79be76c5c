"""The slime's surface: closed, of the body's volume, on the keyframe mesh when the body has its shape, one
closed piece per torn-off blob, within its face budget, and coloured by the particles' speed."""
import os

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from solver.bodies import box, mesh, sphere
from solver.schema import SceneError, check_section
from solver.surface.reconstruct import Reconstructor, pieces_of
from solver.surface.settings import SURFACE as PARAMS

D = 0.01  # spacing, m
STAR = os.path.join(os.path.dirname(__file__), '..', '..', '..', 'config', 'meshes', 'star.stl')


def surface_of(x, v=None, **keys):
    return Reconstructor(check_section(keys, PARAMS, '<test>', 'surface'), D, 1000.0)(x, np.zeros_like(x) if v is None
                                                                                      else v)


def as_mesh(s, piece=None):
    faces = s.faces if piece is None else s.faces[s.piece == piece]
    return trimesh.Trimesh(s.vertices, faces, process=False)


@pytest.mark.parametrize('cell', [0.5, 0.75])
@pytest.mark.parametrize('body', ['ball', 'box'])
def test_the_surface_of_a_body_at_rest_is_closed_and_holds_its_volume(body, cell, rng):
    x = sphere([0, 0, 0], 0.07, D) if body == 'ball' else box([0, 0, 0], [0.12, 0.08, 0.06], D)
    x = x + rng.uniform(-0.02, 0.02) * D  # off the grid's phase
    m = as_mesh(surface_of(x, cell=cell))
    assert m.is_watertight and m.is_winding_consistent
    assert abs(m.volume / (len(x) * D ** 3) - 1.0) < 0.05  # each particle holds a spacing cubed at rest


def test_on_the_keyframe_mesh_when_the_body_has_its_shape():
    """Particles filling the star as a reached keyframe does: the surface lies within a spacing of the star
    (mean and 95th percentile of surface-to-mesh distance) and covers it (mesh-to-surface)."""
    x = mesh(STAR, [0, 0, 0], 1.0, D)
    s = surface_of(x)
    star = trimesh.load(STAR)
    lo, hi = star.bounds
    star.apply_translation(-0.5 * (lo + hi))
    samples, _ = trimesh.sample.sample_surface(star, 300000, seed=1)  # ~0.3 mm apart: far finer than a spacing
    to_mesh, _ = cKDTree(samples).query(s.vertices)
    to_surface, _ = cKDTree(s.vertices).query(samples[::10])
    assert np.mean(to_mesh) < 0.5 * D and np.percentile(to_mesh, 95) < D
    assert np.mean(to_surface) < 0.5 * D and np.percentile(to_surface, 95) < D


def test_a_torn_body_gives_one_closed_piece_per_blob():
    a, b = sphere([0, 0, 0], 0.05, D), sphere([0.16, 0, 0], 0.04, D)
    s = surface_of(np.concatenate([a, b]))
    assert s.pieces == 2
    volumes = sorted(as_mesh(s, k).volume for k in range(2))
    for m in (as_mesh(s, k) for k in range(2)):
        assert m.is_watertight
    assert volumes[0] / (len(b) * D ** 3) == pytest.approx(1.0, abs=0.08)
    assert volumes[1] / (len(a) * D ** 3) == pytest.approx(1.0, abs=0.08)


def test_a_face_budget_is_met_on_a_coarser_grid_and_the_mesh_stays_closed():
    x = sphere([0, 0, 0], 0.07, D)
    free = surface_of(x, max_faces=0)
    budget = len(free.faces) // 3
    r = Reconstructor(check_section({'max_faces': budget}, PARAMS, '<test>', 'surface'), D, 1000.0)
    s = r(x, np.zeros_like(x))
    assert len(s.faces) <= budget and s.cell > free.cell and as_mesh(s).is_watertight
    assert r.cell == s.cell  # kept: the next call starts on the grid that met the budget
    small = sphere([0, 0, 0], 0.03, D)
    for _ in range(3):  # a small body after it: the grid is refined back to the scene's, never past it
        r(small, np.zeros_like(small))
    assert r.cell == free.cell


def test_a_budget_no_grid_can_meet_returns_the_coarsest_surface():
    x = sphere([0, 0, 0], 0.07, D)
    r = Reconstructor(check_section({'max_faces': 10}, PARAMS, '<test>', 'surface'), D, 1000.0)
    s = r(x, np.zeros_like(x))
    assert len(s.faces) > 10 and s.cell == pytest.approx(2.0 * D)  # MAX_CELL: over the budget, said by its size


def test_vertices_carry_the_particles_speed():
    x = box([0, 0, 0], [0.1, 0.1, 0.1], D)
    v = np.zeros_like(x)
    v[:, 0] = np.where(x[:, 0] > 0, 2.0, 0.5)  # two halves at two speeds
    s = surface_of(x, v)
    right, left = s.speed[s.vertices[:, 0] > 0.03], s.speed[s.vertices[:, 0] < -0.03]
    assert np.allclose(right, 2.0, atol=0.05) and np.allclose(left, 0.5, atol=0.05)


def test_no_particles_no_surface():
    s = surface_of(np.zeros((0, 3)))
    assert s.faces.shape == (0, 3) and s.pieces == 0


def test_pieces_match_a_union_find_over_shared_vertices(rng):
    faces = rng.integers(0, 300, size=(120, 3)).astype(np.uint32)
    parent = list(range(300))

    def root(i):
        while parent[i] != i:
            i = parent[i]
        return i
    for a, b, c in faces:
        for u in (b, c):
            parent[root(int(u))] = root(int(a))
    roots = [root(int(f[0])) for f in faces]
    got = pieces_of(faces, 300)
    assert len(set(got)) == len(set(roots))
    assert all((got[i] == got[j]) == (roots[i] == roots[j]) for i in range(120) for j in range(120))


@pytest.mark.parametrize('keys,reason', [
    ({'cell': 0.0}, r'surface\.cell'), ({'iso': 1.5}, r'surface\.iso'), ({'rate': -1}, r'surface\.rate'),
    ({'smoth': 1}, 'unknown key; valid keys here: rate, cell'),
])
def test_bad_surface_keys_are_refused_naming_them(keys, reason):
    with pytest.raises(SceneError, match=reason):
        check_section(keys, PARAMS, '<test>', 'surface')
