"""Keyframe sampling costs the body, not the mesh; meshes without a usable volume are refused."""
import tracemalloc

import numpy as np
import pytest
import trimesh

from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.keyframes.mesh_fill import fill
from solver.lattice import SLAB
from solver.keyframes.sampling import Limits, sample_keyframe

UNLIMITED = Limits(min_volume_ratio=1e-12, max_volume_ratio=1e12)


def peak_mb(run):
    tracemalloc.start()
    try:
        run()
        return tracemalloc.get_traced_memory()[1] / 2**20
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize('side', [0.1, 5.0, 50.0])
def test_memory_does_not_grow_with_the_mesh_extent(tmp_path, side):
    """A 0.1 m, a 5 m and a 50 m cube, 2,000 particles at 1 cm: the same memory (numpy's
    allocations are traced); the old fill at the body's spacing needed (side / 1 cm)^3 points."""
    trimesh.creation.box(extents=(side,) * 3).export(tmp_path / 'cube.stl')
    kf = Keyframe('c', str(tmp_path / 'cube.stl'), step=10)
    got = {}
    assert peak_mb(lambda: got.update(s=sample_keyframe(kf, 2000, 0.01, UNLIMITED))) < 40
    assert got['s'].points.shape == (2000, 3)
    assert got['s'].info['spacing_used'] == pytest.approx(side / 2000 ** (1 / 3), rel=0.1)


def test_a_scale_of_20_costs_what_the_mesh_at_scale_1_costs(tmp_path):
    trimesh.creation.icosphere(radius=0.05).export(tmp_path / 'ball.stl')
    small, large = (peak_mb(lambda s=s: sample_keyframe(Keyframe('b', str(tmp_path / 'ball.stl'), step=10, scale=s),
                                                        3000, 0.01, UNLIMITED)) for s in (1.0, 20.0))
    assert large < 1.5 * small + 5


def test_fill_holds_at_most_a_slab_of_lattice_points_at_once(tmp_path, monkeypatch):
    import solver.keyframes.mesh_fill as mesh_fill
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    seen = []
    real = mesh_fill.inside
    monkeypatch.setattr(mesh_fill, 'inside', lambda mesh, pts: (seen.append(len(pts)), real(mesh, pts))[1])
    pts = fill(box, 0.01)  # a million lattice points
    assert len(pts) == 100 ** 3 and max(seen) <= SLAB and len(seen) > 1


@pytest.mark.parametrize('name', ['flat', 'collinear', 'tiny'])
def test_meshes_without_a_usable_volume_are_refused(tmp_path, name):
    if name == 'flat':
        mesh = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0]],
                               [[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]], process=False)
    elif name == 'collinear':
        mesh = trimesh.Trimesh([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0], [0.1, 1e-9, 0]],
                               [[0, 1, 2], [0, 2, 1], [1, 2, 3], [1, 3, 2]], process=False)
    else:
        mesh = trimesh.creation.box(extents=(0.001,) * 3)  # 1e-9 m^3 against a 2e-3 m^3 body
    mesh.export(tmp_path / f'{name}.stl')
    with pytest.raises(KeyframeError, match='no volume|times the body|flat'):
        sample_keyframe(Keyframe(name, str(tmp_path / f'{name}.stl'), step=10), 2000, 0.01, Limits())


def test_the_volume_limits_are_inclusive_bounds_on_the_ratio(tmp_path):
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(tmp_path / 'box.stl')  # 1e-3 m^3 = 1 x 1000 particles
    kf = Keyframe('b', str(tmp_path / 'box.stl'), step=10)
    assert sample_keyframe(kf, 1000, 0.01, Limits(max_volume_ratio=1.0 + 1e-6)).info['volume_ratio'] == \
        pytest.approx(1.0)
    with pytest.raises(KeyframeError, match='control.max_volume_ratio'):
        sample_keyframe(kf, 1000, 0.01, Limits(max_volume_ratio=0.99))
    with pytest.raises(KeyframeError, match='control.min_volume_ratio'):
        sample_keyframe(kf, 1000, 0.01, Limits(min_volume_ratio=1.01))


def test_the_outline_is_the_scaled_mesh_about_the_particles_centroid(tmp_path):
    trimesh.creation.box(extents=(0.1, 0.2, 0.3)).export(tmp_path / 'box.stl')
    s = sample_keyframe(Keyframe('b', str(tmp_path / 'box.stl'), step=10, scale=2.0), 1500, 0.01, UNLIMITED)
    vertices, faces = s.outline
    assert np.allclose(vertices.max(axis=0) - vertices.min(axis=0), [0.2, 0.4, 0.6], atol=1e-6)
    assert np.allclose(s.points.mean(axis=0), 0.0, atol=1e-12)
    assert np.allclose(vertices.mean(axis=0), 0.0, atol=0.01)  # a box's centroid: where its particles are
    assert faces.dtype == np.uint32 and len(faces) == 12
