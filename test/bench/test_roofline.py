"""The roofline's unit pass is the kernel sum it says it is, and its table counts the step in it."""
import csv
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', '..', 'bench'))
import roofline  # noqa: E402

from solver.neighbors import NeighborGrid  # noqa: E402
from solver.sph_kernel import SIGMA, w  # noqa: E402


def test_the_unit_pass_is_the_cubic_kernel_summed_over_the_table(rng):
    x = rng.uniform(0.0, 0.1, size=(500, 3)).astype(np.float32)
    support = 0.02
    grid = NeighborGrid(len(x), support).build(x)
    out = np.empty(len(x), dtype=np.float32)
    roofline.unit_pass(x, grid.table, grid.counts, np.float32(1.0 / support), out)
    r = np.linalg.norm(x[:, None, :].astype(np.float64) - x[None, :, :], axis=2)  # brute force, every pair
    reference = np.array([sum(w(d, support) for d in row[row < support]) for row in r]) * support ** 3 / SIGMA
    assert np.allclose(out, reference, rtol=1e-4, atol=1e-5)


def test_the_table_counts_every_kernel_and_the_step_in_unit_passes(tmp_path):
    out = tmp_path / 'roofline.csv'
    rows = roofline.main(['--particles', '600', '--untimed', '3', '--repeats', '2', '--quiet-only', '--csv', str(out)])
    with open(out) as f:
        assert [r['kernel'] for r in csv.DictReader(f)] == [r['kernel'] for r in rows]
    by = {r['kernel']: r for r in rows}
    assert {'neighbors: query', 'sph forces', 'sum of kernels', 'step'} <= set(by)
    for r in rows:  # passes are ms per step over the unit's ms, the unit measured in the same run
        assert r['passes'] == r['ms_per_step'] / r['unit_ms'] and r['unit_ms'] > 0
    kernels = [r for r in rows if r['kernel'] not in ('sum of kernels', 'step') and not r['kernel'].startswith('in ')]
    assert by['sum of kernels']['ms_per_step'] == sum(r['ms_per_step'] for r in kernels)
