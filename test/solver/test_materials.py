"""A material per body (solver/materials.py): the scene's keys, one material as today's run, and what the
materials do where they meet."""
import copy

import numba
import numpy as np
import pytest

from solver.metrics import below_surface
from solver.scene import check_body, scene_from_dict
from solver.schema import SceneError
from solver.simulation import Simulation

D = 0.02
WALLS = {'box': {'min': [-0.1, -0.1, 0.0], 'max': [0.1, 0.1, 0.5]}, 'friction': 0.3}
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {}, 'boundary': WALLS}
LAYERS = [{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.2, 0.2, 0.1]},
          {'shape': 'box', 'center': [0, 0, 0.16], 'size': [0.2, 0.2, 0.1]}]


def scene(bodies=LAYERS, materials=None, effects=SLIME, alpha=0.5, **top):
    data = {'spacing': D, 'time': {'dt': 0.002}, 'alpha': alpha, 'effects': copy.deepcopy(effects),
            'bodies': copy.deepcopy(bodies), **top}
    if materials is not None:
        data['materials'] = copy.deepcopy(materials)
    return scene_from_dict(data, source='<test>')


def named(*names):
    return [{**body, 'material': name} for body, name in zip(LAYERS, names)]


def frames(sc, steps):
    """The positions and velocities of `steps` steps, at one thread (the order of a parallel sum is the
    threads')."""
    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        sim = Simulation(sc)
        return [(f.positions.copy(), f.velocities.copy()) for f in (sim.step() for _ in range(steps))]
    finally:
        numba.set_num_threads(threads)


# -- the scene's keys ---------------------------------------------------------------------------------------

@pytest.mark.parametrize('materials, bodies, words', [
    ({'firm': {'densty': 900}}, named('firm', 'firm'), ['materials.firm.densty', 'unknown key', 'density, alpha']),
    ({'firm': {'sph': {'kernel_radius': 3.0}}}, named('firm', 'firm'),
     ['materials.firm.sph.kernel_radius', "scene's for every material", 'effects.sph.kernel_radius',
      'sound_speed, viscosity_rate']),
    ({'firm': {'shape_matching': {'lag_time': 0.2}}}, named('firm', 'firm'),
     ['effects.shape_matching.lag_time', 'response_time, damping_time']),
    ({'firm': {'density': -5.0}}, named('firm', 'firm'), ['materials.firm.density', 'out of range']),
    ({'firm': {}}, named('firm', 'frim'),
     ["bodies[1].material: 'frim' is not a material", 'its materials: scene, firm']),
    ({'firm': {'shape_matching': False, 'alpha': 0.3}}, named('firm', 'firm'),
     ['materials.firm', 'alpha', 'remove alpha or add the missing effect']),
    ({'firm': {'sph': 'soft'}}, named('firm', 'firm'), ['materials.firm.sph', 'expected false', 'a mapping']),
    ({'scene': {}}, named('scene', 'scene'), ["'scene' cannot name a material"]),
])
def test_a_bad_material_is_an_error_naming_the_key_and_the_way_out(materials, bodies, words):
    with pytest.raises(SceneError) as err:
        scene(bodies, materials)
    for word in words:
        assert word in str(err.value)


def test_a_material_naming_an_effect_the_scene_does_not_run_says_where_to_add_it():
    effects = {'gravity': {}, 'sph': {}, 'boundary': WALLS}
    with pytest.raises(SceneError, match=r'materials.firm.shape_matching: the scene does not run shape_matching; '
                                         r'add effects.shape_matching'):
        scene(named('firm', 'firm'), {'firm': {'shape_matching': {'response_time': 0.1}}}, effects, alpha=None)


def test_a_material_takes_the_scenes_keys_it_does_not_set_and_an_inline_one_is_a_material_too():
    sc = scene([{**LAYERS[0], 'material': {'density': 1500.0, 'sph': {'sound_speed': 5.0}}},
                {**LAYERS[1], 'material': 'runny'}],
               {'runny': {'alpha': 0.9, 'shape_matching': {'response_time': 0.05}}},
               alpha=0.4, density=800.0)
    inline, runny = sc.bodies[0].material, sc.bodies[1].material
    assert (inline.density, inline.alpha) == (1500.0, 0.4)
    assert inline.effects['sph'].sound_speed == 5.0 and inline.effects['sph'].kernel_radius == 2.0
    assert (runny.density, runny.alpha) == (800.0, 0.9)
    assert runny.effects['shape_matching'].response_time == 0.05
    assert runny.effects['shape_matching'].lag_time == sc.effects['shape_matching'].lag_time
    assert runny.weights == {'sph': 0.9, 'shape_matching': pytest.approx(0.1)}


def test_the_material_keys_are_documented_in_the_scene_reference():
    from scripts.scene_keys import reference
    text = reference()
    for key in ('materials', 'bodies[].material', 'materials.<name>.density', 'materials.<name>.sph',
                'materials.<name>.shape_matching'):
        assert f'`{key}`' in text


# -- one material is today's run ----------------------------------------------------------------------------

def test_bodies_all_of_one_material_run_bit_for_bit_as_that_material_as_the_scenes_own():
    firm = {'density': 1300.0, 'alpha': 0.3, 'sph': {'viscosity_rate': 20.0},
            'shape_matching': {'response_time': 0.03}}
    as_material = frames(scene(named('firm', 'firm'), {'firm': firm}), 30)
    own = {**SLIME, 'sph': {'viscosity_rate': 20.0}, 'shape_matching': {'response_time': 0.03}}
    as_scene = frames(scene(LAYERS, effects=own, alpha=0.3, density=1300.0), 30)
    for (xa, va), (xb, vb) in zip(as_material, as_scene):
        assert np.array_equal(xa, xb) and np.array_equal(va, vb)


def test_every_body_of_a_material_alike_the_scenes_own_is_the_scenes_run():
    plain = frames(scene(), 20)
    same = frames(scene(named('same', 'same'), {'same': {'density': 1000.0}}), 20)
    assert all(np.array_equal(a[0], b[0]) for a, b in zip(plain, same))
    assert Simulation(scene(named('same', 'same'), {'same': {'density': 1000.0}})).model.phases is False


def test_two_materials_alike_but_for_their_names_are_two_and_do_not_merge():
    sim = Simulation(scene(named('red', 'blue'), {'red': {}, 'blue': {}}))
    sim.step()
    c, body = sim.effects['shape_matching'].clusters, sim.state.body
    assert sim.model.phases and sim.step().materials == ('scene', 'red', 'blue')
    assert all((body[c.table[j, :c.counts[j]]] == body[j]).all() for j in range(len(body)))


def test_two_elastic_materials_at_alpha_0_still_press_on_each_other():
    """Within each, alpha 0 leaves SPH out; across the two, a pair is pressed at full weight, so sph is built."""
    sim = Simulation(two(alpha=0.0))
    assert 'sph' in sim.effects
    for _ in range(300):
        frame = sim.step()
    body = frame.fields['body']
    assert below_surface(frame.positions, body == 0, body == 1, D) <= 0.02


# -- several materials --------------------------------------------------------------------------------------

def two(light=500.0, heavy=1500.0, alpha=0.5, jitter=(0.0, 0.0, 0.0), **kw):
    """A heavy slab (1500 kg/m^3) on the floor and a light one (500) resting on it, in a box as wide."""
    bodies = named('heavy', 'light')
    bodies[1] = {**bodies[1], 'center': list(np.add(bodies[1]['center'], jitter))}
    return scene(bodies, {'heavy': {'density': heavy}, 'light': {'density': light}}, alpha=alpha, **kw)


@pytest.mark.parametrize('alpha', [0.1, 0.5, 0.9])
@pytest.mark.parametrize('jitter', [(0.0, 0.0, 0.0), (0.004, -0.003, 0.002), (-0.005, 0.002, 0.006)])
def test_a_light_slime_rests_on_a_heavy_one_with_at_most_2_percent_below_the_interface(alpha, jitter):
    sim = Simulation(two(alpha=alpha, jitter=jitter))
    for _ in range(500):  # 1 s: settled
        frame = sim.step()
    body = frame.fields['body']
    assert below_surface(frame.positions, body == 0, body == 1, D) <= 0.02
    # settled but for the firm slime's own slow wobble (0.1-0.3 m/s at alpha 0.1 in one material too)
    assert frame.fields['speed'].max() < 0.5


def test_the_multi_phase_density_reads_each_body_at_its_own_rest_density_at_the_interface():
    """One lattice, its lower half heavy (1500) and its upper half light (500), no gap: the number density
    times its own mass reads every interior particle at its own rest density, where the mass sum reads the
    light layer at the interface 30% too dense and the heavy one 10% too light (numpy, all pairs, here)."""
    halves = [{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.2, 0.2, 0.1], 'material': 'heavy'},
              {'shape': 'box', 'center': [0, 0, 0.15], 'size': [0.2, 0.2, 0.1], 'material': 'light'}]
    sim = Simulation(scene(halves, {'heavy': {'density': 1500.0}, 'light': {'density': 500.0}},
                           effects={'sph': {}}, alpha=None))
    sim.step()
    x, mass, rho = sim.state.x.astype(np.float64), sim.state.mass.astype(np.float64), sim.effects['sph'].density
    rho0 = np.where(sim.state.body == 0, 1500.0, 500.0)
    support = 2 * D
    interior = (np.abs(x[:, :2]) < 0.1 - support).all(axis=1) & (x[:, 2] > support) & (x[:, 2] < 0.2 - support)
    assert interior.sum() >= 30
    assert np.abs(rho[interior] / rho0[interior] - 1.0).max() < 1e-4
    r = np.linalg.norm(x[interior, None, :] - x[None, :, :], axis=-1) / support
    w = 8 / (np.pi * support ** 3) * np.where(r <= 0.5, 6 * r ** 3 - 6 * r ** 2 + 1,
                                                np.where(r < 1, 2 * (1 - r) ** 3, 0.0))
    mass_sum = w @ mass
    assert np.abs(mass_sum / rho0[interior] - 1.0).max() > 0.2


def apart(left, right, effects=SLIME, alpha=0.5, **materials):
    """Two boxes 0.25 m apart (further than any kernel or cluster reaches), of materials `left` and `right`."""
    walls = {'box': {'min': [-0.3, -0.1, 0.0], 'max': [0.3, 0.1, 0.5]}, 'friction': 0.3}
    bodies = [{'shape': 'box', 'center': [cx, 0, 0.06], 'size': [0.1, 0.1, 0.1], 'material': m}
              for cx, m in ((-0.15, left), (0.15, right)) if m is not False]
    return scene(bodies, materials or None, effects={**effects, 'boundary': walls}, alpha=alpha)


def test_bodies_of_two_materials_merge_when_one_names_the_other_in_merges_with():
    spans = {}
    for merges in ([], ['b']):
        sim = Simulation(scene(named('a', 'b'), {'a': {'alpha': 0.3, 'merges_with': merges}, 'b': {'alpha': 0.6}}))
        sim.step()
        c, body = sim.effects['shape_matching'].clusters, sim.state.body
        spans[tuple(merges)] = sum(int((body[c.table[j, :c.counts[j]]] != body[j]).sum()) for j in range(len(body)))
    assert spans[()] == 0 and spans[('b',)] > 100  # the slabs, 1.5 spacings apart, share their facing layers
    with pytest.raises(SceneError, match=r"materials.a.merges_with: 'c' is not a material of this scene; its "
                                         r'materials: scene, a, b'):
        scene(named('a', 'b'), {'a': {'merges_with': ['c']}, 'b': {}})


def test_a_fluid_body_and_an_elastic_one_each_move_as_in_a_scene_of_their_own():
    """A material without shape matching is SPH alone (weight 1), one without sph shape matching alone: each
    body of the two-material scene against the same body alone in a one-material scene of that effect."""
    both = Simulation(apart('fluid', 'solid', fluid={'shape_matching': False}, solid={'sph': False}))
    fluid = Simulation(apart(None, False, effects={'gravity': {}, 'sph': {}}, alpha=None))
    solid = Simulation(apart(False, None, effects={'gravity': {}, 'shape_matching': {}}, alpha=None))
    assert both.model.phases and not fluid.model.phases
    c = both.effects['shape_matching']
    for _ in range(100):
        x, single = both.step().positions, (fluid.step().positions, solid.step().positions)
    body = both.frame().fields['body']
    assert (c.clusters.counts[both.state.body == 0] == 0).all()
    for b, alone in enumerate(single):
        assert np.abs(x[body == b] - alone).max() < 1e-4  # float rounding apart: the kernels differ
    assert np.ptp(x[body == 0, 2]) < 0.5 * np.ptp(x[body == 1, 2])  # and the fluid flowed out flat


def test_clusters_never_span_two_materials_and_bodies_of_one_still_merge():
    third = {**LAYERS[0], 'center': [0, 0, 0.27]}  # 1.5 spacings above the second
    bodies = [{**b, 'material': m} for b, m in zip(LAYERS + [third], ('a', 'b', 'b'))]
    sim = Simulation(scene(bodies, {'a': {'alpha': 0.3}, 'b': {'alpha': 0.6}}))
    sim.step()
    c = sim.effects['shape_matching'].clusters
    material, body = sim.state.material, sim.state.body
    pairs = [(j, i) for j in range(sim.state.count) for i in c.table[j, :c.counts[j]]]
    assert all(material[i] == material[j] for j, i in pairs)
    assert any(body[i] != body[j] for j, i in pairs)  # the two bodies of b, 1.5 spacings apart, share clusters
    assert sim.model.phases


def test_a_run_back_to_one_material_takes_that_materials_blend_not_the_several_ones():
    sim = Simulation(scene(named('firm', 'runny'), {'firm': {'alpha': 0.05}, 'runny': {'alpha': 0.95}}))
    sim.step()
    sim.remove_body(1)
    assert not sim.model.phases
    assert sim.weights() == {'sph': 0.05, 'shape_matching': pytest.approx(0.95)}


def test_a_reset_keeps_the_material_names_a_spawn_added():
    sim = Simulation(scene(named('heavy')[:1], {'heavy': {'density': 1500.0}}))
    sim.keep_start()
    sim.add_body(check_body({**LAYERS[1], 'material': {'density': 700.0}}, '<test>', 'spawn', sim.scene))
    assert sim.material_names == ['scene', 'heavy', 'spawn.material']
    sim.reset()
    assert sim.material_names == ['scene', 'heavy', 'spawn.material'] and sim.state.count < 600
    assert set(sim.step().fields['material']) == {1}


def test_a_material_merging_with_a_fluid_gets_no_cluster_of_it():
    sim = Simulation(scene(named('firm', 'fluid'), {'firm': {'alpha': 0.3, 'merges_with': ['fluid']},
                                                    'fluid': {'shape_matching': False}}))
    sim.step()
    c, body = sim.effects['shape_matching'].clusters, sim.state.body
    assert (c.counts[body == 1] == 0).all()
    assert all((body[c.table[j, :c.counts[j]]] == 0).all() for j in np.flatnonzero(body == 0))


def test_the_memory_estimate_counts_the_effects_a_material_runs():
    from solver import footprint
    alone = scene(LAYERS, effects=SLIME, alpha=1.0)  # the scene's own blend leaves shape matching out
    both = scene(named('a', 'b'), {'a': {'alpha': 0.5}, 'b': {}}, alpha=1.0)
    names = [{p.name for p in footprint.estimate(sc).parts} for sc in (alone, both)]
    assert not any(n.startswith('shape_matching') for n in names[0])
    assert any(n.startswith('shape_matching') for n in names[1])


def test_a_live_alpha_is_refused_in_a_scene_of_several_materials():
    sim = Simulation(two())
    with pytest.raises(ValueError, match='alpha is per material'):
        sim.set_alpha(0.4)
    sim.set_alpha(None)  # the scene's blend: nothing to change


def test_each_particle_carries_its_materials_index_among_the_runs_material_names_in_the_frame():
    sim = Simulation(two())
    frame = sim.step()
    assert [m.name for m in sim.model.materials] == ['heavy', 'light']
    assert frame.materials == ('scene', 'heavy', 'light')  # the scene's own, then its materials in file order
    assert np.array_equal(frame.fields['material'], frame.fields['body'] + 1)


def test_a_body_of_another_material_spawned_makes_the_run_several_materials():
    kinds = {'heavy': {'density': 1500.0}, 'light': {'density': 500.0}}
    sim = Simulation(scene(named('heavy')[:1], kinds))
    assert not sim.model.phases
    count = len(sim.step().positions)
    body = check_body({**LAYERS[1], 'material': 'light'}, '<test>', 'spawn', sim.scene)
    assert sim.add_body(body) == 1
    assert sim.model.phases and [m.name for m in sim.model.materials] == ['heavy', 'light']
    masses = {b: set(sim.state.mass[sim.state.body == b].tolist()) for b in (0, 1)}
    assert len(masses[0]) == len(masses[1]) == 1
    assert masses[0].pop() == pytest.approx(3 * masses[1].pop(), rel=1e-6)  # 1500 against 500 kg/m^3
    for _ in range(50):
        frame = sim.step()
    assert frame.is_finite() and len(frame.positions) > count
    assert frame.materials == ('scene', 'heavy', 'light')
    assert np.array_equal(frame.fields['material'], np.where(frame.fields['body'] == 1, 2, 1))
