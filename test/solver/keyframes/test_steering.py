"""Keyframes that address a body: the body is steered as it would be alone, the others move as if no keyframe
were given, each body follows its own schedule, keyframes with and without a body are never mixed, and bodies
spawned or removed beside a steered one leave its steering as it was (those of a removed body are dropped)."""
import numpy as np
import pytest
from simhelpers import FLOOR, reached, run_steps, scene

from solver.keyframes.keyframe import Keyframe, KeyframeError
from solver.keyframes.sampling import Limits, sample_keyframe
from solver.scene import check_body
from solver.schema import SceneError
from solver.simulation import Simulation

STAR, TORUS = 'config/meshes/star.stl', 'config/meshes/torus.stl'
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.1, 'response_time': 0.0189824}, 'boundary': FLOOR}
# three balls 0.3 m apart: never near enough to touch (support 2 spacings), so each can be compared to itself alone
BALLS = [{'shape': 'sphere', 'center': [x, 0.0, 0.06], 'radius': 0.03} for x in (-0.3, 0.0, 0.3)]
CLOSE = 1e-6  # m: the same physics summed in another order (threads, slots): far below a spacing (0.01)
# alone, the body's particles come in another order, and the pairing (an assignment) may break its ties otherwise
LIKE_ALONE = 0.02  # spacings: of the RMS at the keyframe (about 0.5 spacings)


def sim_of(bodies, keyframes=(), **top):
    return Simulation(scene(bodies, SLIME, alpha=0.2, control={'method': 'reference'},
                            keyframes=[dict(kf) for kf in keyframes], **top))


def star(body, step=40, mesh=STAR, kf_id='star'):
    x = BALLS[body]['center'][0] if body is not None else 0.0
    return {'id': kf_id, 'mesh': mesh, 'step': step, 'position': [x, 0.0, 0.03], 'fit_volume': True, 'body': body}


def alone(k, keyframes, steps):
    """Ball k alone, with the same keyframes (they steer every particle, its own): (last Frame, events)."""
    single = [{**kf, 'body': None} for kf in keyframes]
    return run_steps(sim_of([BALLS[k]], single), steps)


def of_body(frame, k):
    return frame.positions[frame.fields['body'] == k]


def test_a_body_is_steered_as_it_would_be_alone_and_the_others_move_as_without_the_keyframe():
    frame, events = run_steps(sim_of(BALLS, [star(1)]), 45)
    free, _ = run_steps(sim_of(BALLS), 45)
    steered, steered_events = alone(1, [star(1)], 45)
    for k in (0, 2):
        assert np.abs(of_body(frame, k) - of_body(free, k)).max() < CLOSE
    hit, = reached(events)
    want, = reached(steered_events)
    assert hit['rms_spacings'] == pytest.approx(want['rms_spacings'], abs=LIKE_ALONE) and hit['rms_spacings'] < 1.0
    assert hit['chamfer_spacings'] == pytest.approx(want['chamfer_spacings'], abs=LIKE_ALONE)
    assert np.abs(of_body(frame, 1).mean(axis=0) - steered.positions.mean(axis=0)).max() < 1e-4
    started, = [e for e in events if e.kind == 'keyframe_started']
    assert started.body == 1 and started.targets.shape == of_body(frame, 1).shape
    assert started.fields()['body'] == 1 and frame.metrics['body'] == 1


def test_each_body_follows_its_own_schedule_as_if_it_were_the_only_one_steered():
    keyframes = [star(0, step=30, kf_id='a'), star(2, step=50, mesh=TORUS, kf_id='b')]
    frame, events = run_steps(sim_of(BALLS, keyframes), 55)
    assert [(h['keyframe'], h['step']) for h in reached(events)] == [('a', 30), ('b', 50)]
    for k, kf in ((0, keyframes[0]), (2, keyframes[1])):
        steered, _ = run_steps(sim_of(BALLS, [kf]), 55)
        assert np.abs(of_body(frame, k) - of_body(steered, k)).max() < CLOSE
    assert set(frame.metrics['bodies']) == {0, 2} and frame.metrics['body'] == 0


def test_keyframes_with_and_without_a_body_are_not_mixed_and_a_body_must_exist():
    sim = sim_of(BALLS)
    sim.add_keyframe(Keyframe('all', STAR, step=40, fit_volume=True))
    with pytest.raises(KeyframeError, match=r"keyframes for every particle are scheduled \('all'\).*give every keyframe a body"):
        sim.add_keyframe(Keyframe('one', STAR, step=40, fit_volume=True, body=1))
    sim.clear_keyframes()
    sim.add_keyframe(Keyframe('one', STAR, step=40, fit_volume=True, body=1))
    with pytest.raises(KeyframeError, match=r"keyframes for body 1 are scheduled \('one'\)"):
        sim.add_keyframe(Keyframe('all', STAR, step=40, fit_volume=True))
    with pytest.raises(KeyframeError, match='body 3 does not exist: the run has bodies 0 to 2'):
        sim.add_keyframe(Keyframe('far', STAR, step=40, fit_volume=True, body=3))
    assert sim.keyframe_ids() == {'one'} and sim.steered_bodies() == {1}
    sim.add_keyframe(Keyframe('one', STAR, step=40, fit_volume=True, body=2))  # the same id: moved to body 2
    assert sim.keyframe_ids() == {'one'} and sim.steered_bodies() == {2}


def test_a_keyframe_for_a_body_is_sampled_for_its_particles():
    sim = sim_of(BALLS[:1] + [{**BALLS[2], 'radius': 0.04}])
    count = sim.keyframe_count(1)
    assert count == int((sim.state.body == 1).sum()) and count != sim.keyframe_count(0)
    kf = Keyframe('star', STAR, step=40, fit_volume=True, body=1)
    with pytest.raises(KeyframeError, match='sampled for another body'):
        sim.add_keyframe(kf, sample_keyframe(kf, sim.keyframe_count(0), sim.model.spacing, Limits()))
    sim.add_keyframe(kf, sample_keyframe(kf, count, sim.model.spacing, Limits()))


def test_scene_keyframes_name_bodies_that_exist_and_all_or_none_do():
    with pytest.raises(SceneError, match=r'keyframes\[0\].body: 5 is not a body here \(0 to 2\)'):
        sim_of(BALLS, [star(None) | {'body': 5}])
    with pytest.raises(SceneError, match='some give a body and some do not'):
        sim_of(BALLS, [star(0, kf_id='a'), star(None, kf_id='b')])


def test_a_body_spawned_beside_a_steered_one_leaves_its_steering_as_it_was():
    sim = sim_of(BALLS[:2], [star(1)])
    run_steps(sim, 20)
    assert sim.add_body(check_body(BALLS[2], '<test>', 'spawn')) == 2
    frame, events = run_steps(sim, 25)
    unspawned = sim_of(BALLS[:2], [star(1)])
    steered, steered_events = run_steps(unspawned, 45)
    assert np.abs(of_body(frame, 1) - of_body(steered, 1)).max() < CLOSE
    assert reached(events)[0]['rms_spacings'] == pytest.approx(reached(steered_events)[0]['rms_spacings'], abs=1e-6)


def test_removing_a_body_before_a_steered_one_renumbers_it_and_removing_it_drops_its_keyframes():
    sim = sim_of(BALLS, [star(2, step=60)])
    run_steps(sim, 20)
    sim.remove_body(0)  # body 2 becomes 1 and goes on
    assert sim.steered_bodies() == {1} and [e.keyframe.body for e in sim.steering.ordered()] == [1]
    run_steps(sim, 20)
    kept, _ = run_steps(sim_of(BALLS, [star(2, step=60)]), 40)
    assert np.abs(of_body(sim.frame(), 1) - of_body(kept, 2)).max() < CLOSE
    sim.remove_body(1)  # the steered one: its keyframe goes with it, told in the next frame
    frame, events = run_steps(sim, 1)
    assert sim.keyframe_ids() == set() and sim.steered_bodies() == set()
    kinds = [(e.kind, getattr(e, 'reason', '')) for e in events]
    assert ('keyframe_released', 'body 1 was removed') in kinds
    assert any(k == 'warning' and "keyframes 'star' are dropped" in r for k, r in kinds)


def test_a_reset_with_body_keyframes_is_bit_identical_to_a_fresh_run():
    fresh, _ = run_steps(sim_of(BALLS, [star(0, kf_id='a'), star(2, kf_id='b', step=30)]), 35)
    sim = sim_of(BALLS, [star(0, kf_id='a'), star(2, kf_id='b', step=30)])
    sim.keep_start()
    run_steps(sim, 12)
    sim.reset()
    again, _ = run_steps(sim, 35)
    assert np.abs(again.positions - fresh.positions).max() < CLOSE


def test_a_step_one_bodys_control_makes_fail_releases_that_bodys_keyframe_only():
    sim = sim_of(BALLS, [star(0, kf_id='a'), star(2, kf_id='b')], guard={'max_speed': 6.0})
    broken = sim.steering.controls[2]
    steer = broken.adjust_velocity

    def too_fast(substep, dv):  # as a broken control might: 20 m/s, far over the guard's 6 m/s
        steer(substep, dv)
        if broken.current is not None:
            dv[broken.members.slots, 0] = 20.0 - sim.state.v[broken.members.slots, 0]

    broken.adjust_velocity = too_fast
    frame = sim.step()
    assert frame.redone >= 1 and sim.keyframe_ids() == {'a'}
    assert [(e.kind, e.id, e.body) for e in frame.events if e.kind == 'keyframe_released'] == [('keyframe_released', 'b', 2)]
    frame, _ = run_steps(sim, 5)
    assert frame.metrics['keyframe'] == 'a' and frame.fields['speed'].max() < 3.0


def test_a_spawn_carries_everything_a_steered_controller_keeps_but_what_belongs_to_the_state():
    from solver.keyframes.steering import BOUND
    sim = sim_of(BALLS[:2], [star(1)])
    run_steps(sim, 10)
    before = sim.steering.controls[1]
    before._eased = (0.2, 0.04, 1.5)  # as _fit_easing leaves it: the segment's progress goes on from there
    kept = {name: value for name, value in vars(before).items() if name not in BOUND}
    sim.add_body(check_body(BALLS[2], '<test>', 'spawn'))
    after = sim.steering.controls[1]
    assert after is not before and after.state is sim.state
    assert all(vars(after)[name] is value for name, value in kept.items()), sorted(kept)
    assert after._eased == (0.2, 0.04, 1.5)
