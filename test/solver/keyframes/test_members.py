"""The steered particles of one body: found by label after any reorder, gathered and scattered exactly as
numpy's fancy indexing does, and every particle's case is the State's own arrays (nothing copied)."""
import numpy as np
import pytest
from simhelpers import FLOOR, scene

from solver.keyframes import members as mb
from solver.simulation import Simulation


def test_select_gather_and_scatter_match_numpy(rng):
    labels = rng.integers(0, 3, size=400).astype(np.int32)
    out = np.empty(int((labels == 1).sum()), dtype=np.int64)
    assert mb._select(labels, 1, out) == len(out)
    assert np.array_equal(out, np.flatnonzero(labels == 1))
    assert mb._select(labels, 1, out[:3]) == len(out)  # counts past a short buffer, writes none beyond it
    source = rng.normal(size=(400, 3)).astype(np.float32)
    compact = np.empty((len(out), 3), dtype=np.float32)
    mb.gather(source, out, compact)
    assert np.array_equal(compact, source[out])
    full = source.copy()
    mb.scatter(compact * 2.0, out, full)
    want = source.copy()
    want[out] = source[out] * 2.0
    assert np.array_equal(full, want)


def two_balls():
    bodies = [{'shape': 'sphere', 'center': [x, 0.0, 0.06], 'radius': 0.03} for x in (-0.2, 0.2)]
    return Simulation(scene(bodies, {'gravity': {}, 'boundary': FLOOR}))


def test_a_body_is_found_again_after_a_reorder_and_every_particle_is_the_state_itself(rng):
    sim = two_balls()
    whole = mb.Members(sim.state)
    assert whole.x is sim.state.x and whole.v is sim.state.v and whole.slots is None
    one = mb.Members(sim.state, 1)
    ids = set(one.ids())
    sim.reorder(rng.permutation(sim.state.count))
    one.locate()
    one.gather_state()
    assert set(one.ids()) == ids and (sim.state.body[one.slots] == 1).all()
    assert np.array_equal(one.x, sim.state.x[one.slots])
    with pytest.raises(ValueError, match='body 2 has no particles'):
        mb.Members(sim.state, 2)
