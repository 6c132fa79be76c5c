"""The estimate before a build: particle counts equal to what sampling makes (counted, not made), bytes per
particle within 10% of the arrays a built and stepped simulation holds (walked, every effect mix), refusals
that name the figures, and no test allocates what it refuses."""
from dataclasses import replace

import numpy as np
import pytest

from solver import bodies, footprint
from solver.neighbors import NeighborGrid
from solver.scene import scene_from_dict
from solver.simulation import Simulation

FLOOR = {'box': {'min': [-0.5, -0.5, 0.0], 'max': [0.5, 0.5, 0.5]}}
MIXES = {
    'gravity': {'gravity': {}, 'boundary': FLOOR},
    'sph': {'gravity': {}, 'sph': {}, 'boundary': FLOOR},
    'shape matching': {'gravity': {}, 'shape_matching': {}, 'boundary': FLOOR},
    'both': {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.3}, 'boundary': FLOOR},
    'wide kernel': {'sph': {'kernel_radius': 3.0}, 'shape_matching': {'cluster_radius': 2.5}, 'boundary': FLOOR},
    'colliders': {'gravity': {}, 'sph': {}, 'colliders': {'shapes': [{'name': 'ball', 'shape': 'sphere',
                                                                       'radius': 0.02, 'position': [0, 0, 0.2]}]}},
}


def scene(effects, integrator='explicit', keyframes=(), spacing=0.01, alpha=0.3):
    both = 'sph' in effects and 'shape_matching' in effects
    return scene_from_dict({'spacing': spacing, 'alpha': alpha if both else None,
                            'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.1], 'radius': 0.06},
                                       {'shape': 'box', 'center': [0.2, 0, 0.1], 'size': [0.05, 0.04, 0.03]}],
                            'time': {'dt': 0.002, 'integrator': integrator}, 'effects': effects,
                            'keyframes': list(keyframes)}, base_dir='config/scenes')


def array_bytes(obj, seen=None, depth=0):
    """Bytes of the numpy arrays reachable from `obj` through the solver's own objects, each buffer once."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 10:
        return 0
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        base = obj
        while isinstance(base.base, np.ndarray):
            base = base.base
        if base is not obj and id(base) in seen:
            return 0
        seen.add(id(base))
        return base.nbytes
    if isinstance(obj, dict):
        items = list(obj.values()) + list(obj.keys())
    elif isinstance(obj, (list, tuple)):
        items = obj
    elif type(obj).__module__.startswith('solver') and hasattr(obj, '__dict__'):
        items = vars(obj).values()
    else:
        return 0
    return sum(array_bytes(v, seen, depth + 1) for v in items)


TRANSIENT = ('frames', 'keyframe sampling')  # not held between steps: the walk cannot see them
TABLE = ': table ('  # a neighbour table's part: as wide as a squeezed body needs, which a body at rest may not be


def held_tables(sim):
    """Bytes per particle of the neighbour tables (and their counts) built: how wide each grew depends on
    particles at exactly the radius (float rounding, so the processor), a width of 96 or 192 at 3 spacings."""
    grids = [sim.substep.grid] + [getattr(e, 'clusters', None) for e in sim.effects.values()]
    return sum(g.table.nbytes + g.counts.nbytes for g in grids if isinstance(g, NeighborGrid)) / sim.model.count


def estimated_and_held(s):
    """(estimate, bytes per particle it expects held between steps, bytes per particle held after 3 steps,
    particles built). The neighbour tables are asserted to be covered by their parts, and counted at the width
    estimated: whether one grew is float rounding, not what the estimate is to be tested against."""
    estimate = footprint.estimate(s)
    sim = Simulation(s)
    for _ in range(3):
        sim.step()
    tables = held_tables(sim)
    expected_tables = sum(p.bytes for p in estimate.parts if TABLE in p.name)
    assert tables <= expected_tables + 1e-9, (tables, expected_tables)
    expected = sum(p.bytes for p in estimate.parts if not p.name.startswith(TRANSIENT))
    return estimate, expected, array_bytes(sim) / sim.model.count - tables + expected_tables, sim.model.count


@pytest.mark.parametrize('integrator', ['explicit', 'sweeps'])
@pytest.mark.parametrize('mix', list(MIXES))
def test_bytes_per_particle_are_those_a_stepped_simulation_holds(mix, integrator):
    estimate, expected, held, built = estimated_and_held(scene(MIXES[mix], integrator))
    assert estimate.particles == built
    assert abs(expected - held) < 0.1 * held, (expected, held)


def test_keyframe_arrays_are_counted_too():
    _, expected, held, _ = estimated_and_held(scene(MIXES['both'], 'sweeps', [
        {'id': 'star', 'mesh': '../meshes/star.stl', 'time': 0.5, 'fit_volume': True}]))
    assert abs(expected - held) < 0.1 * held, (expected, held)


def test_keyframes_that_address_each_body_are_counted_too():
    _, expected, held, _ = estimated_and_held(scene(MIXES['both'], 'sweeps', [
        {'id': 'star', 'mesh': '../meshes/star.stl', 'time': 0.5, 'fit_volume': True, 'body': 0},
        {'id': 'torus', 'mesh': '../meshes/torus.stl', 'time': 0.6, 'fit_volume': True, 'body': 1}]))
    assert abs(expected - held) < 0.1 * held, (expected, held)


def test_counts_equal_what_sampling_makes(rng=np.random.default_rng(31)):
    for _ in range(100):
        c, r, d = rng.uniform(-1, 1, 3), rng.uniform(0.003, 0.2), rng.uniform(0.004, 0.03)
        assert footprint.sphere_count(c, r, d) == len(bodies.sphere(c, r, d))
        size = rng.uniform(0.001, 0.3, 3)
        assert footprint.box_count(size, d) == len(bodies.box(c, size, d))
        h = rng.uniform(0.003, 0.3)
        assert footprint.cylinder_count(c, r, h, d) == len(bodies.cylinder(c, r, h, d))


def test_a_mesh_body_is_counted_from_its_volume_within_a_few_percent():
    s = scene_from_dict({'spacing': 0.01, 'bodies': [{'shape': 'mesh', 'mesh': '../meshes/star.stl'}],
                         'time': {'dt': 0.002}, 'effects': {'gravity': {}}}, base_dir='config/scenes')
    counts, exact = footprint.body_counts(s)
    made = len(bodies.sample(s.bodies[0], s.spacing, s.base_dir))
    assert not exact and abs(counts[0] - made) < 0.05 * made


DEFAULT = 'config/scenes/default.yaml'


def fine_default(spacing):
    from solver.scene import load_scene
    return replace(load_scene(DEFAULT), spacing=spacing)


def test_the_default_scene_at_1_2_mm_is_refused_under_a_limit_naming_count_estimate_and_way_out():
    s = fine_default(0.0012)  # about 5.8 million particles: estimated, never built
    fp = footprint.estimate(s)
    assert 5.5e6 < fp.particles < 6.2e6
    with pytest.raises(footprint.TooBig) as err:
        footprint.check(fp, s, limit=4 * 2 ** 30)
    text = str(err.value)
    assert f'{fp.particles:,} particles' in text and 'GiB' in text and 'limit of 4.00 GiB' in text
    assert 'use a spacing of about' in text and 'raise --max-memory' in text
    finer = float(text.split('use a spacing of about ')[1].split(' m')[0])
    assert footprint.estimate(replace(s, spacing=finer)).total < 4 * 2 ** 30  # the way out fits


def test_what_the_machine_has_is_the_limit_when_none_is_given(monkeypatch):
    s = fine_default(0.0012)
    fp = footprint.estimate(s)
    monkeypatch.setattr(footprint, 'available_bytes', lambda: 2 * 2 ** 30)
    with pytest.raises(footprint.TooBig, match='the 2.00 GiB this machine has available'):
        footprint.check(fp, s)
    monkeypatch.setattr(footprint, 'available_bytes', lambda: 64 * 2 ** 30)
    footprint.check(fp, s)  # fits: nothing raised
    with pytest.raises(footprint.TooBig, match='limit of 1.00 GiB'):
        footprint.check(fp, s, limit=2 ** 30)


def test_memory_amounts_parse_and_bad_ones_say_the_form():
    assert footprint.parse_bytes('8G') == 8 * 2 ** 30 and footprint.parse_bytes('500M') == 500 * 2 ** 20
    assert footprint.parse_bytes('2.5GiB') == int(2.5 * 2 ** 30) and footprint.parse_bytes('1e9') == 10 ** 9
    for bad in ('lots', '-1G', '', 'G', 'nanG'):
        with pytest.raises(ValueError, match='memory'):
            footprint.parse_bytes(bad)


def test_every_effect_names_modules_that_hold_kernels():
    """kernels_cached looks for numba's index files of these modules: one without an @njit kernel never has
    any, and every scene with that effect would be estimated as compiling (125 MB too many)."""
    import glob
    import os

    from solver import effects as effect_registry
    for name, module in effect_registry.REGISTRY.items():
        cls = effect_registry.load(name).Effect
        for stem in cls.kernel_modules or (footprint.module_stem(module),):
            sources = glob.glob(os.path.join('solver', '**', f'{stem}.py'), recursive=True)
            assert sources and any('@njit' in open(path).read() for path in sources), (name, stem)


@pytest.mark.parametrize('name', ['default.yaml', 'plate_weigh.yaml', 'merge.yaml'])
def test_the_first_state_kept_for_a_reset_is_estimated_within_a_quarter(name):
    """sim_node keeps a copy of the first state (Simulation.keep_start): its estimate against the bytes of that
    copy (pickled: its arrays' bytes and little more)."""
    import pickle
    from solver.scene import load_scene
    scene = load_scene(f'config/scenes/{name}')
    sim = Simulation(scene)
    sim.prepare()
    sim.keep_start()
    part = next(p for p in footprint.estimate(scene, start_kept=True).parts if p.name.startswith('the first state'))
    held = len(pickle.dumps(sim._start))
    assert abs(part.bytes * sim.model.count / held - 1.0) < 0.25, (part.bytes * sim.model.count, held)
    assert not any(p.name.startswith('the first state') for p in footprint.estimate(scene).parts)
