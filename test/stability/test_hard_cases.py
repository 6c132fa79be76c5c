"""Hard cases that must stay numerically stable, each small enough to run in
seconds and each asserting numbers ("finite" = no NaN or Inf at any step:
Simulation.step() raises UnstableError at the first non-finite value, too
fast a particle or one outside the domain, so every loop below also proves
the health check passed at every step)."""
import math
import os

import numpy as np
import pytest
import trimesh
from simhelpers import best_fit_rms, reached, run_steps, scene

from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.metrics import angular_momentum, connected_components, kinetic_energy
from solver.scene import scene_from_dict
from solver.simulation import Simulation

SPACING, DT = 0.01, 0.002
BOX = {'box': {'min': [-0.1, -0.1, 0.0], 'max': [0.1, 0.1, 0.2]}, 'friction': 0.3}
SLIME = {'gravity': {}, 'sph': {'sound_speed': 3.0, 'viscosity_rate': 52.6803},
         'shape_matching': {'response_time': 0.0189824, 'cluster_radius': 1.8, 'lag_time': 0.1, 'refresh_time': 0.01},
         'boundary': BOX}  # the default scene's material
STAR = os.path.abspath('config/meshes/star.stl')


def run(sim, steps):
    """Step and return the largest speed seen (each step health-checked)."""
    top = 0.0
    for _ in range(steps):
        top = max(top, float(sim.step().fields['speed'].max()))
    return top


def inside(x, box=BOX['box'], tol=1e-6):
    """Every particle in the box (up to float32 rounding of a position put back on a wall)."""
    return bool(((x >= np.array(box['min']) - tol) & (x <= np.array(box['max']) + tol)).all())


def test_01_a_resting_block_settles_for_2000_steps():
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0.03], 'size': [0.08, 0.08, 0.06]}], SLIME, alpha=0.2))
    run(sim, 1500)
    energies = []
    for _ in range(500):
        frame = sim.step()
        energies.append(kinetic_energy(sim.model.mass, sim.state.v))
        assert inside(frame.positions)
    density_error = np.median(np.abs(sim.effects['sph'].density / sim.model.rest_density - 1.0))
    assert max(energies) < 1e-5          # J, for 0.38 kg: rms speed under 7 mm/s (measured 1.8e-6)
    assert density_error < 0.08          # median |rho / rho0 - 1|, surface included (measured 0.047)
    assert frame.fields['speed'].max() < 0.02  # m/s (measured 0.008)


@pytest.mark.parametrize('start', ['half spacing', 'duplicated particles'])
def test_02_a_compressed_start_stays_finite_and_slow(start):
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.06, 0.06, 0.06]}], SLIME, alpha=0.2))
    count = sim.model.count
    centre = sim.state.x.mean(axis=0)
    if start == 'half spacing':
        sim.state.x[:] = centre + 0.5 * (sim.state.x - centre)
    else:
        sim.state.x[count // 2:2 * (count // 2)] = sim.state.x[:count // 2]  # half the particles on top of the others
    top = run(sim, 300)
    assert top < 1.0 * SPACING / DT        # never a spacing per step (measured 0.35 and 0.16 of it)
    assert sim.state.x.shape[0] == count and inside(sim.state.x)


@pytest.mark.parametrize('body', [
    {'shape': 'box', 'size': [0.01, 0.01, 0.01]},        # one particle
    {'shape': 'box', 'size': [0.08, 0.01, 0.01]},        # collinear
    {'shape': 'box', 'size': [0.08, 0.08, 0.01]},        # planar
], ids=['one particle', 'collinear', 'planar'])
def test_03_degenerate_clusters_give_proper_rotations(body, rng):
    sim = Simulation(scene([{**body, 'center': [0, 0, 0]}], {'shape_matching': {'response_time': 0.00288539, 'damping_time': 0.0}}))
    sim.state.v[:] = rng.normal(scale=0.2, size=sim.state.v.shape)
    for _ in range(40):
        sim.step()
        rot = sim.effects['shape_matching'].rot[:sim.model.count]
        assert np.isfinite(rot).all()
        assert np.abs(np.linalg.det(rot) - 1.0).max() < 1e-6
        assert np.abs(np.einsum('nji,njk->nik', rot, rot) - np.eye(3)).max() < 1e-6


def test_03_coincident_particles_give_proper_rotations():
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0], 'size': [0.03, 0.03, 0.03]}],
                           {'shape_matching': {'response_time': 0.00288539, 'damping_time': 0.0}}))
    sim.state.x[:] = sim.state.x.mean(axis=0)  # every particle at one point
    for _ in range(20):
        sim.step()
        rot = sim.effects['shape_matching'].rot[:sim.model.count]
        assert np.isfinite(rot).all() and np.abs(np.linalg.det(rot) - 1.0).max() < 1e-6
    assert np.isfinite(sim.state.x).all()


def test_04_a_mirrored_body_turns_back_into_its_rest_shape():
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0], 'size': [0.06, 0.04, 0.03]}],
                           {'shape_matching': {'reference': 'rest', 'response_time': 0.00288539, 'damping_time': 0.0}}))
    rest = sim.model.rest_positions.copy()
    sim.state.x[:, 0] = 2 * rest[:, 0].mean() - sim.state.x[:, 0]  # inverted: no rotation maps it onto the rest shape
    start = best_fit_rms(rest, sim.state.x)
    for step in range(1, 81):
        sim.step()
        rot = sim.effects['shape_matching'].rot[:sim.model.count]
        assert np.abs(np.linalg.det(rot) - 1.0).max() < 1e-6
        if step == 40:
            assert best_fit_rms(rest, sim.state.x) < 0.05 * start   # measured 0.033
    assert best_fit_rms(rest, sim.state.x) < 1e-3 * start           # measured 3.6e-4


def test_05_a_spinning_elastic_body_keeps_its_shape_and_angular_momentum():
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0], 'size': [0.08, 0.04, 0.04]}],
                           {'shape_matching': {'reference': 'rest', 'response_time': 0.00288539, 'damping_time': 0.0}}))
    rest = sim.model.rest_positions.copy()
    centre = sim.state.x.mean(axis=0)
    sim.state.v[:] = np.cross([0.0, 0.0, 2 * np.pi], sim.state.x - centre)  # one turn a second
    l0 = angular_momentum(sim.model.mass, sim.state.x - centre, sim.state.v)[2]
    for _ in range(500):  # 1 s
        sim.step()
    l1 = angular_momentum(sim.model.mass, sim.state.x - sim.state.x.mean(axis=0), sim.state.v)[2]
    assert best_fit_rms(rest, sim.state.x) < 0.05 * SPACING       # measured 0.006 spacings
    assert abs(l1 - l0) / l0 < 0.02  # per second (measured 0.4%; 83% lost with 3 iterations from the last rotation)


@pytest.mark.own_sampling
def test_06_pulled_apart_fast_it_tears_into_pieces_with_few_strays():
    bodies = [{'shape': 'box', 'center': [-0.02, 0, 0], 'size': [0.04, 0.03, 0.03], 'velocity': [-3.0, 0, 0]},
              {'shape': 'box', 'center': [0.02, 0, 0], 'size': [0.04, 0.03, 0.03], 'velocity': [3.0, 0, 0]}]
    effects = {k: v for k, v in SLIME.items() if k not in ('gravity', 'boundary')}
    effects['shape_matching'] = {**effects['shape_matching'], 'lag_time': 0.01}
    sim = Simulation(scene(bodies, effects, alpha=0.2))
    assert len(connected_components(sim.state.x, 1.8 * SPACING)[1]) == 1
    run(sim, 60)
    sizes = connected_components(sim.state.x, 1.8 * SPACING)[1]
    assert len(sizes) >= 2 and sorted(sizes)[-2] > 0.3 * sizes.sum()   # two real pieces
    stranded = sizes[sizes < 5].sum()
    assert stranded <= 0.02 * sizes.sum()


def test_07_pressed_together_for_a_second_they_merge_without_a_speed_spike():
    bodies = [{'shape': 'sphere', 'center': [-0.045, 0, 0], 'radius': 0.03, 'velocity': [0.2, 0, 0]},
              {'shape': 'sphere', 'center': [0.045, 0, 0], 'radius': 0.03, 'velocity': [-0.2, 0, 0]}]
    effects = {k: v for k, v in SLIME.items() if k not in ('gravity', 'boundary')}
    sim = Simulation(scene(bodies, effects, alpha=0.2))
    top = run(sim, 500)
    assert len(connected_components(sim.state.x, 1.8 * SPACING)[1]) == 1
    assert top < 0.4   # never faster than the two close on each other (measured 0.33 m/s, at contact)


def keyframed(method, alpha=0.5, control=None, dt=DT, sm=None, keyframe=None, walls=None):
    data = {'spacing': SPACING, 'alpha': alpha,
            'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.06], 'radius': 0.03}], 'time': {'dt': dt},
            'effects': {'gravity': {}, 'sph': {}, 'shape_matching': sm or {},
                        'boundary': walls or {'box': {'min': [-0.2, -0.2, 0], 'max': [0.2, 0.2, 0.3]}}},
            'keyframes': [keyframe or {'id': 'star', 'mesh': STAR, 'time': 0.04, 'fit_volume': True,
                                       'position': [0, 0, 0.03]}],
            'control': {'method': method, **(control or {})}}
    return Simulation(scene_from_dict(data))


@pytest.mark.parametrize('alpha', [0.0, 1.0])
@pytest.mark.parametrize('method, control', [('blend', {'beta': 0.0}), ('blend', {'beta': 1.0}),
                                             ('direct', {'speed': 1e-3}), ('direct', {'speed': 100.0})])
def test_08_parameter_corners_stay_finite(alpha, method, control):
    sim = keyframed(method, alpha=alpha, control=control)
    assert np.isfinite(reached(run_steps(sim, 40)[1])[0]['rms'])


def test_08_a_direct_speed_beyond_the_remaining_distance_lands_without_oscillating():
    # 0.2 m per step asked; the control's own bound raised to match (the health check's half, 25 m/s, still holds)
    sim = keyframed('direct', control={'speed': 100.0, 'max_speed': 100.0, 'after_last': 'hold'})
    distances = []
    for _ in range(30):
        sim.step()
        distances.append(np.linalg.norm(sim.state.x - sim.control.targets, axis=1))
    later = np.array(distances[5:])
    assert later.max() < 0.01 * SPACING   # on the target, and it stays there: no overshoot either way


def test_09_an_open_mesh_is_filled_by_winding_number_and_every_particle_paired(tmp_path):
    box = trimesh.creation.box(extents=[0.06, 0.06, 0.06])
    open_box = trimesh.Trimesh(box.vertices, box.faces[:-2])  # one side missing
    path = tmp_path / 'open.stl'
    open_box.export(path)
    sim = keyframed('direct', keyframe={'id': 'open', 'mesh': str(path), 'time': 0.04, 'position': [0, 0, 0.03]})
    run(sim, 20)
    targets = sim.control.targets
    assert len(np.unique(targets.round(6), axis=0)) == sim.model.count   # a one-to-one pairing
    assert np.isfinite(sim.control.metrics['rms'])


def test_09_a_mesh_far_bigger_than_the_body_is_sampled_to_the_body_count():
    # 2,200 times the body's volume: over the default control.max_volume_ratio (1000), so allowed here
    sim = keyframed('direct', control={'max_volume_ratio': 1e4}, keyframe={'id': 'big', 'mesh': STAR, 'time': 0.04, 'scale': 3.0,
                                        'position': [0, 0, 0.1]})
    run(sim, 20)
    assert sim.control.targets.shape == sim.state.x.shape
    info = sim.keyframe_sampling()['big']
    assert info['volume_ratio'] > 20 and info['spacing_ratio'] > 2   # spread out to cover the mesh
    assert np.isfinite(sim.control.metrics['rms'])


def test_09_a_target_a_hundred_body_sizes_away_stays_finite():
    """On an open floor: inside a box the keyframe would be moved within the walls."""
    floor = {'planes': [{'point': [0, 0, -0.05], 'normal': [0, 0, 1]}]}
    sim = keyframed('direct', control={'speed': 0.5}, walls=floor,
                    keyframe={'id': 'far', 'mesh': STAR, 'time': 0.04, 'fit_volume': True, 'position': [6.0, 0, 0.03]})
    run(sim, 20)
    assert np.isfinite(sim.control.metrics['rms']) and sim.control.metrics['rms'] > 5.0


def test_09_a_missing_or_empty_mesh_is_a_clean_error(tmp_path):
    sim = keyframed('direct')
    with pytest.raises(KeyframeError, match='does not exist|cannot read|no such'):
        sim.add_keyframe(Keyframe('gone', str(tmp_path / 'gone.stl'), step=100))
    (tmp_path / 'empty.stl').write_text('solid empty\nendsolid empty\n')
    with pytest.raises(KeyframeError):
        sim.add_keyframe(Keyframe('empty', str(tmp_path / 'empty.stl'), step=100))


def test_10_the_time_step_halved_and_doubled():
    """direct and blend steer in time, so the keyframe RMS hardly moves with dt; under reference control
    the material in seconds is the same at every dt, but the pose and reference steering see fewer steps."""
    for method, bound in (('direct', 0.02), ('blend', 0.05), ('reference', 0.5)):
        rms = {}
        for dt in (0.001, 0.002, 0.004):
            sim = keyframed(method, dt=dt)
            rms[dt] = reached(run_steps(sim, int(round(0.04 / dt)))[1])[0]['rms_spacings']
        for dt in (0.001, 0.004):
            assert abs(rms[dt] - rms[0.002]) < bound * rms[0.002], (method, rms)


@pytest.mark.own_stepping
@pytest.mark.own_sampling  # its 4 ms is five times too long at its own spacing's kernel support
def test_10_adaptive_substeps_keep_the_cfl_bound_and_save_a_stiff_scene():
    stiff = {'spacing': SPACING, 'bodies': [{'shape': 'box', 'center': [0, 0, 0.03], 'size': [0.06, 0.06, 0.06]}],
             'effects': {'gravity': {}, 'sph': {'sound_speed': 10.0}, 'boundary': BOX}}
    from solver.health import UnstableError
    fixed = Simulation(scene_from_dict({**stiff, 'time': {'dt': 0.004}}))
    with pytest.raises(UnstableError, match='speed over'):
        run(fixed, 300)  # 0.4 H / c is 0.8 ms: 4 ms is five times too long
    adaptive = Simulation(scene_from_dict({**stiff, 'time': {'dt': 0.004, 'adaptive': {'cfl': 0.3}}}))
    for _ in range(300):
        frame = adaptive.step()
        assert frame.substeps < 16 and frame.cfl_number <= 0.3 + 1e-9
    assert frame.substeps >= 5   # the sound-speed limit: 4 ms / 0.8 ms


def test_11_a_body_thrown_at_a_wall_at_high_speed_stays_inside():
    sim = Simulation(scene([{'shape': 'sphere', 'center': [0, 0, 0.1], 'radius': 0.03, 'velocity': [40.0, 0, 0]}],
                           SLIME, alpha=0.2, guard={'max_speed': 100.0}))
    for _ in range(100):
        frame = sim.step()
        assert inside(frame.positions)


@pytest.mark.own_sampling
@pytest.mark.parametrize('factor', [4, 8])
def test_12_the_same_scene_at_4x_and_8x_the_particles_stays_finite(factor):
    radius = 0.03 * factor ** (1 / 3)
    sim = Simulation(scene([{'shape': 'sphere', 'center': [0, 0, 0.1], 'radius': radius}], SLIME, alpha=0.2))
    assert sim.model.count > factor * 100
    top = run(sim, 100)
    assert top < 2.0 and inside(sim.state.x)


# -- 13: colliders that move hard (issue 28): finite, bounded, and no particle left inside -------
def box_depth(x, report, halves):
    """How far each particle is inside a box collider at its reported pose (plain numpy, scipy's rotation)."""
    from scipy.spatial.transform import Rotation
    w, a, b, c = report.orientation
    local = Rotation.from_quat([a, b, c, w]).inv().apply(x - np.array(report.position))
    q = np.abs(local) - np.asarray(halves)
    return np.maximum(-(np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)), 0.0)


def sphere_depth(x, report, radius):
    return np.maximum(radius - np.linalg.norm(x - np.array(report.position), axis=1), 0.0)


STEP60 = {'dt': 1 / 60, 'integrator': 'sweeps', 'substeps': 2, 'adaptive': {'cfl': 1.0, 'force': None, 'sound': None}}
BALL = [{'shape': 'sphere', 'center': [0, 0, 0.05], 'radius': 0.05}]
TURNED = [0.7071068, 0.0, 0.7071068, 0.0]  # a plate standing across the x axis
ROOM = {'box': {'min': [-0.3, -0.3, 0.0], 'max': [0.3, 0.3, 0.3]}, 'friction': 0.3}


def collider_run(shapes, steps, depth, bodies=BALL, **top):
    """Step a ball (or `bodies`) with these colliders; the largest speed and the deepest particle left inside,
    each step."""
    effects = {**SLIME, 'boundary': ROOM, 'colliders': {'shapes': shapes}}
    sim = Simulation(scene(bodies, effects, alpha=0.2, dt=STEP60['dt'], time=STEP60, **top))
    top = worst = 0.0
    for _ in range(steps):
        frame = sim.step()
        top = max(top, float(frame.fields['speed'].max()))
        worst = max([worst] + [float(depth(frame.positions, r).max()) for r in frame.reports['colliders']])
        assert inside(frame.positions, ROOM['box'])
    return top, worst, frame


def test_13_a_collider_teleported_into_the_body_pushes_it_out():
    top, worst, frame = collider_run([{'name': 'rock', 'shape': 'sphere', 'radius': 0.03, 'path': [
        {'time': 0.0, 'position': [0.0, 0.0, 0.5]}, {'time': 0.2, 'position': [0.0, 0.0, 0.5]},
        {'time': 0.2167, 'position': [0.0, 0.0, 0.04]}]}], 40, lambda x, r: sphere_depth(x, r, 0.03))
    assert worst < 0.1 * SPACING and top < 6.0 and frame.is_finite()


def test_13_a_thin_plate_at_2_m_per_s_sweeps_the_body_without_a_particle_crossing_it(integrator, request):
    if integrator == 'fast':  # a known limit, kept visible: it passes at 10, 11, 12 and 14 mm
        request.applymarker(pytest.mark.xfail(strict=True, reason='at 12.6 mm (and 15 mm) spacing 2 of 280 particles '
                                              "slip under the plate's edge on the floor and stay behind it "
                                              '(docs/stability.md, known limit)'))
    halves = (0.1, 0.1, 0.002)  # 4 mm thick, 0.4 spacings
    top, worst, frame = collider_run([{'name': 'blade', 'shape': 'box', 'size': [0.2, 0.2, 0.004], 'path': [
        {'time': 0.0, 'position': [-0.1, 0.0, 0.1], 'orientation': TURNED},
        {'time': 0.15, 'position': [0.2, 0.0, 0.1], 'orientation': TURNED}]}], 9,
        lambda x, r: box_depth(x, r, halves))
    assert worst < 0.1 * SPACING and top < 6.0
    assert frame.positions[:, 0].min() > 0.2 - 0.002 - 1e-6  # where it stops, every particle is ahead of it


def test_13_a_pinch_to_a_fifth_of_the_body_height_between_two_plates():
    halves = (0.15, 0.15, 0.01)
    plates = [{'name': name, 'shape': 'box', 'size': [0.3, 0.3, 0.02], 'path': [
        {'time': 0.0, 'position': [0.0, 0.0, z0]}, {'time': 0.5, 'position': [0.0, 0.0, z1]}]}
        for name, z0, z1 in (('top', 0.11, 0.06), ('bottom', -0.01, 0.04))]  # the gap: 10 cm to 2 cm
    top, worst, frame = collider_run(plates, 45, lambda x, r: box_depth(x, r, halves))
    assert worst < 0.1 * SPACING and top < 6.0
    between = np.abs(frame.positions[:, 0]) < 0.15
    assert (np.abs(frame.positions[between, 2] - 0.05) <= 0.01 + 1e-6).all()  # squeezed into the gap


def test_13_a_paddle_spinning_at_20_rad_per_s_inside_the_body():
    halves = (0.06, 0.005, 0.03)
    path = [{'time': t, 'position': [0.0, 0.0, 0.05], 'orientation': [math.cos(10 * t), 0.0, 0.0, math.sin(10 * t)]}
            for t in np.arange(0.0, 1.01, 0.05)]
    top, worst, frame = collider_run([{'name': 'paddle', 'shape': 'box', 'size': [0.12, 0.01, 0.06],
                                       'path': path}], 60, lambda x, r: box_depth(x, r, halves))
    assert worst < 0.1 * SPACING and top < 6.0
    assert abs(frame.reports['colliders'][0].angular[2] - 20.0) < 1e-6


TWO = {'firm': {'density': 1200.0, 'alpha': 0.05},
       'runny': {'density': 800.0, 'alpha': 0.95, 'sph': {'viscosity_rate': 5.0}},
       'light': {'density': 500.0, 'alpha': 0.4}, 'heavy': {'density': 1500.0, 'alpha': 0.6},
       'fluid': {'shape_matching': False}, 'solid': {'alpha': 0.0}}


def test_14_two_materials_in_one_pinch_between_two_plates():
    """A firm ball and a runny one side by side, squeezed to a fifth of their height: each stays finite,
    inside the gap and out of the plates."""
    halves = (0.15, 0.15, 0.01)
    plates = [{'name': name, 'shape': 'box', 'size': [0.3, 0.3, 0.02], 'path': [
        {'time': 0.0, 'position': [0.0, 0.0, z0]}, {'time': 0.5, 'position': [0.0, 0.0, z1]}]}
        for name, z0, z1 in (('top', 0.11, 0.06), ('bottom', -0.01, 0.04))]
    balls = [{'shape': 'sphere', 'center': [cx, 0, 0.05], 'radius': 0.038, 'material': m}  # as much as the ball
             for cx, m in ((-0.04, 'firm'), (0.04, 'runny'))]  # of test_13's pinch

    top, worst, frame = collider_run(plates, 45, lambda x, r: box_depth(x, r, halves), balls, materials=TWO)
    assert worst < 0.1 * SPACING and top < 6.0
    between = np.abs(frame.positions[:, 0]) < 0.15
    assert (np.abs(frame.positions[between, 2] - 0.05) <= 0.01 + 1e-6).all()
    assert set(np.unique(frame.fields['material'])) == {1, 2}  # firm and runny, the scene's own unused


@pytest.mark.parametrize('upper, lower', [('heavy', 'light'), ('firm', 'runny'), ('fluid', 'solid')])
def test_14_a_heavier_or_firmer_body_dropped_on_another_material_stays_finite_and_comes_to_rest(upper, lower,
                                                                                              integrator, request):
    """A heavy slab dropped onto a light one (the unstable order), a firm one onto a runny one, a fluid onto
    an elastic one (alpha 0: SPH only across the two): three seconds at the default scene's steps, with the
    sound limit that a fluid at full weight needs at them (in one material too: without it a pure fluid or
    the runny slime alone passes 6 m/s under sweeps)."""
    if integrator == 'fast' and lower in ('runny', 'solid'):  # a known limit, kept visible
        request.applymarker(pytest.mark.xfail(strict=True, reason='the fast preset has no sound limit: a fluid at '
                                              'full weight in one material too (two slabs of it) reaches 7.4 m/s, '
                                              'the runny slime 3.2 m/s (docs/stability.md, known limit)'))
    slabs = [{'shape': 'box', 'center': [0, 0, 0.03], 'size': [0.2, 0.2, 0.06], 'material': lower},
             {'shape': 'box', 'center': [0, 0, 0.15], 'size': [0.2, 0.2, 0.06], 'material': upper}]
    steps = {**STEP60, 'adaptive': {**STEP60['adaptive'], 'sound': 0.4}}
    sim = Simulation(scene(slabs, SLIME, alpha=0.3, dt=STEP60['dt'], time=steps, materials=TWO))
    top = run(sim, 150)
    late = run(sim, 30)
    frame = sim.frame()
    assert frame.is_finite() and inside(frame.positions)
    assert top < 2.0  # a drop of 6 cm reaches 1.1 m/s
    assert late < 0.5
