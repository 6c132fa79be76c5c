"""Bodies added to and removed from a running simulation, each claim measured: a new body moves as the same
body started alone at that moment, the particles that were there go on as they would have, a removed body's
particles leave the frames and the rest go on, a body outside the walls, inside a collider or under a scheduled
keyframe is refused with the reason and nothing changes, and a reset goes back to the scene's bodies."""
import numpy as np
import pytest
from simhelpers import FLOOR, scene

from solver.scene import check_body
from solver.simulation import Simulation
from solver.spawn import SpawnError

SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {'response_time': 0.0189824, 'lag_time': 0.1},
         'boundary': FLOOR}
LEFT = {'shape': 'sphere', 'center': [-0.3, 0.0, 0.06], 'radius': 0.04}
RIGHT = {'shape': 'box', 'center': [0.3, 0.0, 0.2], 'size': [0.05, 0.05, 0.05]}  # 0.6 m away: never touching


def body(data):
    return check_body(data, '<test>', 'spawn')


def run(sim, steps):
    frame = None
    for _ in range(steps):
        frame = sim.step()
    return frame


def test_a_spawned_body_moves_as_that_body_started_alone_and_the_others_go_on_as_before():
    alone_left = Simulation(scene([LEFT], SLIME, alpha=0.2))
    run(alone_left, 40)
    sim = Simulation(scene([LEFT], SLIME, alpha=0.2))
    run(sim, 15)
    before = sim.model.count
    assert sim.add_body(body(RIGHT)) == 1
    assert sim.model.count == before + 125 and sim.state.step == 15
    frame = run(sim, 25)
    alone_right = Simulation(scene([RIGHT], SLIME, alpha=0.2))
    run(alone_right, 25)
    left = frame.fields['body'] == 0
    assert left[:before].all() and not left[before:].any()  # the new particles come after, in the frames too
    # the same physics (the clusters are rebuilt once more, the particles summed in another order): within 1 um
    assert np.abs(frame.positions[left] - alone_left.frame().positions).max() < 1e-6
    fell = alone_right.frame().positions
    assert fell[:, 2].mean() < 0.2 - 0.01  # it did fall
    assert np.abs(frame.positions[~left] - fell).max() < 1e-6


def test_a_removed_body_leaves_the_frames_and_the_rest_go_on():
    sim = Simulation(scene([LEFT, RIGHT], SLIME, alpha=0.2))
    alone = Simulation(scene([LEFT], SLIME, alpha=0.2))
    run(sim, 10)
    run(alone, 10)
    sim.remove_body(1)
    frame = run(sim, 20)
    expected = run(alone, 20)
    assert frame.positions.shape == expected.positions.shape and set(frame.fields['body']) == {0}
    assert np.abs(frame.positions - expected.positions).max() < 1e-6
    assert sim.add_body(body(RIGHT)) == 1  # and one can come back
    with pytest.raises(SpawnError, match='no body 5'):
        sim.remove_body(5)
    sim.remove_body(0)
    with pytest.raises(SpawnError, match="only one"):
        sim.remove_body(0)


@pytest.mark.parametrize('data, reason', [
    ({'shape': 'sphere', 'center': [0.0, 0.0, 1.98], 'radius': 0.05}, 'outside the walls'),
    ({'shape': 'sphere', 'center': [0.0, 0.0, 0.0], 'radius': 0.05}, 'outside the walls'),
    ({'shape': 'box', 'center': [0.0, 0.3, 0.3], 'size': [0.05, 0.05, 0.05]}, "overlaps collider 'hand'"),
])
def test_a_body_that_does_not_fit_is_refused_and_nothing_changes(data, reason):
    effects = {**SLIME, 'colliders': {'shapes': [{'name': 'hand', 'shape': 'sphere', 'radius': 0.05,
                                                  'position': [0.0, 0.32, 0.3]}]}}
    sim = Simulation(scene([LEFT], effects, alpha=0.2))
    run(sim, 3)
    x = sim.state.x.copy()
    with pytest.raises(SpawnError, match=reason):
        sim.add_body(body(data))
    assert sim.model.count == len(x) and np.array_equal(sim.state.x, x) and len(sim.scene.bodies) == 1


def test_bodies_do_not_change_under_a_scheduled_keyframe():
    sim = Simulation(scene([LEFT], SLIME, alpha=0.2, keyframes=[{'id': 'star', 'mesh': 'config/meshes/star.stl', 'time': 0.5,
                                                      'fit_volume': True}]))
    with pytest.raises(SpawnError, match="keyframes without a body are scheduled \\('star'\\).*DELETEALL.*name the body"):
        sim.add_body(body(RIGHT))
    sim.clear_keyframes()
    assert sim.add_body(body(RIGHT)) == 1


def test_a_reset_goes_back_to_the_scenes_bodies_bit_for_bit():
    sim = Simulation(scene([LEFT], SLIME, alpha=0.2))
    fresh = Simulation(scene([LEFT], SLIME, alpha=0.2))
    expected = run(fresh, 10).positions
    sim.keep_start()
    run(sim, 5)
    sim.add_body(body(RIGHT))
    run(sim, 5)
    sim.reset()
    assert sim.model.count == fresh.model.count and len(sim.scene.bodies) == 1
    assert np.array_equal(run(sim, 10).positions, expected)


def test_a_cylinder_body_is_the_lattice_points_within_its_radius_and_height():
    """Every lattice point (the body's own lattice, extended two rows each way) inside the cylinder, none other."""
    from solver import bodies
    from solver.lattice import grid_points
    c, r, h, d = np.array([0.1, -0.2, 0.3]), 0.05, 0.08, 0.01
    points = bodies.cylinder(c, r, h, d)
    lo = points.min(axis=0)
    axes = [lo[k] + d * np.arange(-2, round((points[:, k].max() - lo[k]) / d) + 3) for k in range(3)]
    grid = grid_points(*axes)
    inside = grid[(np.hypot(grid[:, 0] - c[0], grid[:, 1] - c[1]) <= r + 1e-9) & (np.abs(grid[:, 2] - c[2]) <= h / 2 + 1e-9)]
    assert len(points) == len(inside) > 0
    assert np.abs(np.sort(points, axis=0) - np.sort(inside, axis=0)).max() < 1e-9
    assert np.allclose(points.mean(axis=0), c)  # centred on it


def test_a_body_put_in_place_of_another_is_one_rebuild_and_the_rest_go_on():
    sim = Simulation(scene([LEFT, RIGHT], SLIME, alpha=0.2))
    alone = Simulation(scene([LEFT], SLIME, alpha=0.2))
    run(sim, 5)
    run(alone, 5)
    moved = {**RIGHT, 'center': [0.3, 0.2, 0.3]}
    assert sim.add_body(body(moved), instead=1) == 1 and len(sim.scene.bodies) == 2
    frame = run(sim, 10)
    left = frame.fields['body'] == 0
    assert np.abs(frame.positions[left] - run(alone, 10).positions).max() < 1e-6
    assert frame.positions[~left][:, 1].mean() == pytest.approx(0.2, abs=1e-3)  # the new box, not the old one
    with pytest.raises(SpawnError, match='no body 2'):
        sim.add_body(body(moved), instead=2)


def test_a_scenes_spawns_add_and_remove_bodies_at_their_times_as_the_calls_do():
    """spawns: a box added at 0.02 s and the ball removed at 0.04 s, against the same done by hand at those steps."""
    timed = Simulation(scene([LEFT], SLIME, alpha=0.2, spawns=[{'time': 0.04, 'remove': 0},
                                                                 {'time': 0.02, 'body': RIGHT}]))
    by_hand = Simulation(scene([LEFT], SLIME, alpha=0.2))
    run(by_hand, 10)
    by_hand.add_body(body(RIGHT))
    run(by_hand, 10)
    by_hand.remove_body(0)
    expected = run(by_hand, 10).positions
    frames = [timed.step() for _ in range(30)]
    assert [len(f.positions) for f in frames[9:12]] == [257, 382, 382]  # the step from 0.02 s has the box
    assert len(frames[19].positions) == 382 and len(frames[20].positions) == 125
    assert np.array_equal(frames[-1].positions, expected)


def test_spawns_are_checked_when_the_scene_is_read():
    from solver.schema import SceneError
    with pytest.raises(SceneError, match='exactly one of body'):
        scene([LEFT], SLIME, alpha=0.2, spawns=[{'time': 0.1}])
    with pytest.raises(SceneError, match=r'spawns\[0\].body.shape'):
        scene([LEFT], SLIME, alpha=0.2, spawns=[{'time': 0.1, 'body': {'shape': 'cone'}}])
    with pytest.raises(SceneError, match='a keyframe without a body pairs every particle.*keyframes.k..body'):
        scene([LEFT], SLIME, alpha=0.2, spawns=[{'time': 0.1, 'remove': 0}],
              keyframes=[{'id': 'star', 'mesh': 'config/meshes/star.stl', 'time': 0.5, 'fit_volume': True}])
