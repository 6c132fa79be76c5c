"""Keyframes that ask more than a slime can do (far away, high up, upside down, a chain of them, each due
soon) on the default scene's material and step: never unstable, announced as late when that is known, and
reached eventually, through slime-sim as a user runs it. The same through the node with an rclpy client is
in test/slime_ros/ros/test_sim_node.py."""
import json
import os

import pytest
import yaml
from simhelpers import UPSIDE_DOWN, demanding_scene

from slime_ros.offline import runner
from solver.frame import KeyframeReached
from solver.health import UnstableError
from solver.keyframes.keyframe import Keyframe
from solver.scene import scene_from_dict
from solver.simulation import Simulation

STAR = os.path.abspath('config/meshes/star.stl')


def star(kf_id, at, position, orientation=(1.0, 0.0, 0.0, 0.0)):
    return {'id': kf_id, 'mesh': STAR, 'time': at, 'position': list(position), 'orientation': list(orientation),
            'fit_volume': True}


# due 0.1 s after the start, 0.35-0.55 m from the ball: 3 m/s (control.max_speed) cannot cover that in time
CASES = {
    'far to the side': [star('side', 0.1, (0.45, 0.0, 0.03))],
    'high above the floor': [star('high', 0.1, (0.0, 0.0, 0.6))],
    'upside down': [star('flipped', 0.1, (0.0, 0.0, 0.03), UPSIDE_DOWN)],
    'a chain 0.1 s apart': [star('one', 0.1, (0.4, 0.0, 0.03)), star('two', 0.2, (-0.4, 0.0, 0.5)),
                            star('three', 0.3, (0.0, 0.4, 0.03), UPSIDE_DOWN)],
}


def notices(summary, kind):
    return [n for n in summary['notices'] if n['kind'] == kind]


@pytest.mark.parametrize('case', list(CASES))
def test_a_demanding_keyframe_is_reached_late_through_slime_sim(case, tmp_path):
    scene = tmp_path / 'scene.yaml'
    scene.write_text(yaml.safe_dump(demanding_scene(CASES[case])))
    assert runner.main([str(scene), '--out', str(tmp_path / 'o'), '--no-progress']) == 0
    summary = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    assert summary['unstable'] is None and summary['steps'] == 150
    ids = [kf['id'] for kf in CASES[case]]
    late = {n['id']: n for n in notices(summary, 'keyframe_late')}
    reached = {n['id']: n for n in notices(summary, 'keyframe_reached_late')}
    assert set(late) == set(ids)  # every one announced
    assert set(reached) == set(ids), summary['notices']  # each shape reached eventually, in turn
    assert [n['id'] for n in sorted(reached.values(), key=lambda n: n['step'])] == ids
    assert all(n['rms_spacings'] <= 0.5 for n in reached.values())
    for before, kf_id in zip([None] + ids, ids):
        n = late[kf_id]
        # when it was known: before its time, or as its turn came (the step after the one before was reached)
        known = max(round(n['target_time'] / summary['dt']), reached[before]['step'] + 1 if before else 0)
        assert n['step'] <= known
        assert n['expected_lateness'] > 0 and n['distance_left'] > 0.1
    # the bounds did it: no keyframe had to be released for a failed step
    assert not notices(summary, 'warning') and summary['steps_redone'] == 0
    at_time = {hit['keyframe']: hit['rms_spacings'] for hit in summary['keyframes']['reached']}
    assert set(at_time) == set(ids) and all(rms > 0.5 for rms in at_time.values())  # reported as it was


def test_release_at_its_time_moves_on_and_announces_the_keyframe_unreachable():
    data = demanding_scene(CASES['a chain 0.1 s apart'], steps=60)
    data['control']['late'] = 'release'
    sim = Simulation(scene_from_dict(data, source='<test>', base_dir='config/scenes'))
    events = []
    for _ in range(60):
        events += sim.step().events
    unreachable = [e.id for e in events if e.kind == 'keyframe_unreachable']
    assert unreachable == ['one', 'two', 'three']  # foreseen for each, as each starts
    assert [e.keyframe for e in events if isinstance(e, KeyframeReached)] == ['one', 'two', 'three']
    assert not [e for e in events if e.kind == 'keyframe_reached_late']


def test_a_late_keyframe_is_given_up_after_max_lateness():
    data = demanding_scene([star('side', 0.1, (0.45, 0.0, 0.03))], steps=30)
    data['control']['max_lateness'] = 0.05  # the side needs about 0.15 s more
    sim = Simulation(scene_from_dict(data, source='<test>', base_dir='config/scenes'))
    events = []
    for _ in range(30):
        events += [(sim.state.step + 1, e) for e in sim.step().events]
    kinds = [e.kind for _, e in events if e.kind.startswith('keyframe_') and e.kind != 'keyframe_started']
    assert kinds == ['keyframe_late', 'keyframe_unreachable', 'keyframe_reached', 'keyframe_unreachable']
    given_up = [(step, e) for step, e in events if e.kind == 'keyframe_unreachable'][-1]
    assert given_up[1].details['lateness'] == pytest.approx(0.05, abs=sim.dt)


def test_a_step_the_control_makes_fail_releases_that_keyframe_and_goes_on():
    """The fallback behind the bounds: a control that commands 20 m/s (as a broken one might) fails the
    health check; the keyframe is released, the step taken again without it, and the run goes on."""
    data = demanding_scene([star('sane', 0.4, (0.0, 0.0, 0.03))], steps=10)
    sim = Simulation(scene_from_dict(data, source='<test>', base_dir='config/scenes'))
    sim.add_keyframe(Keyframe('broken', STAR, time=0.2, position=(0.0, 0.0, 0.03), fit_volume=True))
    steer = sim.control.adjust_velocity

    def broken(substep, dv):
        steer(substep, dv)
        if sim.control.current is not None and sim.control.current.entry.keyframe.id == 'broken':
            dv[:, 0] = 20.0 - sim.state.v[:, 0]  # 0.33 m in the step: inside the box, far over 6 m/s

    sim.control.adjust_velocity = broken
    frame = sim.step()
    assert frame.redone >= 1 and sim.keyframe_ids() == {'sane'}
    kinds = [(e.kind, getattr(e, 'id', None)) for e in frame.events]
    assert ('keyframe_released', 'broken') in kinds and ('warning', 'broken') in kinds
    warning = next(e for e in frame.events if e.kind == 'warning')
    assert 'health check' in warning.reason and "keyframes's velocity change" in warning.reason
    for _ in range(5):
        frame = sim.step()
    assert frame.metrics['keyframe'] == 'sane' and frame.fields['speed'].max() < 3.0
    stopping = Simulation(scene_from_dict(data, source='<test>', base_dir='config/scenes'))
    stopping.stop_on_keyframe_failure = True
    stopping.add_keyframe(Keyframe('broken', STAR, time=0.2, position=(0.0, 0.0, 0.03), fit_volume=True))
    steer_too = stopping.control.adjust_velocity

    def broken_too(substep, dv):
        steer_too(substep, dv)
        dv[:, 0] = 20.0 - stopping.state.v[:, 0]

    stopping.control.adjust_velocity = broken_too
    with pytest.raises(UnstableError, match='keyframes'):
        stopping.step()
