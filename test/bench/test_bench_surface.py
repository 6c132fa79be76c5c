"""bench/bench_surface.py's rival route, marching cubes over a splatted density: closed, about the body's volume
(so the comparison with splashsurf is fair), and its quality figures are what trimesh says."""
import importlib.util
import os

import numpy as np
import pytest
import trimesh

from solver.bodies import sphere

SPEC = importlib.util.spec_from_file_location('bench_surface', os.path.join('bench', 'bench_surface.py'))
bench_surface = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(bench_surface)
D = 0.01


@pytest.mark.parametrize('cell', [0.5, 0.75])
def test_marching_cubes_over_the_splatted_density_is_closed_and_holds_the_body(cell):
    x = sphere([0.0, 0.0, 0.0], 0.07, D)
    vertices, faces = bench_surface.splatted_marching_cubes(x, D, cell * D)
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    assert mesh.is_watertight and mesh.volume > 0  # outward normals
    assert abs(mesh.volume / (len(x) * D ** 3) - 1.0) < 0.1


def test_quality_counts_pieces_and_measures_against_the_mesh():
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    two = trimesh.util.concatenate([ball, ball.copy().apply_translation([0.2, 0, 0])])
    q = bench_surface.quality(np.asarray(two.vertices), np.asarray(two.faces), 1, D, star=ball)
    assert q['pieces'] == 2 and q['closed'] and q['volume ratio'] == pytest.approx(2 * ball.volume / D ** 3)
    assert q['to star p95'] > 10  # the far ball is 0.15 m from it: 15 spacings
    assert q['star to it mean'] < 0.03  # every point of the ball is on the surface (to the samples' spacing)


def test_the_splat_kernel_matches_its_numpy_reference(rng):
    x = sphere([0.0, 0.0, 0.0], 0.04, D) + rng.normal(scale=0.2 * D, size=(1, 3))
    x = x + rng.normal(scale=0.1 * D, size=x.shape)
    for cell in (0.5 * D, 0.75 * D):
        lo, shape, reach = bench_surface.splat_grid(x, D, cell)
        grid = np.zeros(shape)
        bench_surface.splat(x, lo, cell, D, reach, grid)
        assert np.allclose(grid, bench_surface.splat_density(x, D, cell), rtol=1e-12, atol=1e-12)
        assert grid.max() > 1.0  # an interior node sums many particles
