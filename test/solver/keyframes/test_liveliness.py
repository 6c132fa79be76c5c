"""control.liveliness: the dial's ends (exact at rest, equation 4 alone), the coasting pose against numpy, what
the dial keeps of the slime's motion on a body that falls onto a floor, bad values refused, and a live change
that goes on with the keyframe under way."""
import re

import numpy as np
import pytest
from simhelpers import demanding_scene, run_steps

from solver import character
from solver.keyframes import arrival as arr
from solver.keyframes import control as ctl
from solver.keyframes.keyframe import Keyframe
from solver.scene import SceneError, scene_from_dict
from solver.simulation import Simulation


def quick(liveliness=None, **control):
    """The default scene's material, step and control on a 6 cm ball dropped from 4 cm above the floor, the star
    fitted to it on the floor at 0.5 s (step 30): scripts/paper_experiment.py --quick."""
    data = demanding_scene([{'id': 'star', 'mesh': 'config/meshes/star.stl', 'time': 0.5,
                             'position': [0.0, 0.0, 0.02], 'fit_volume': True}], steps=48)
    data['bodies'][0]['center'] = [0.0, 0.0, 0.1]
    if liveliness is not None:
        data['control']['liveliness'] = liveliness
    data['control'].update(control)
    return Simulation(scene_from_dict(data, source='<test>'))


def run(sim, steps):
    """Per step: the internal speed (solver.character) and the RMS; the RMS at the keyframe's step."""
    speeds, at_key = [], None
    for _ in range(steps):
        frame = sim.step()
        speeds.append(character.internal_speed(sim.state.mass, sim.state.x, sim.state.v))
        if frame.step == 30:
            at_key = frame.metrics['rms_spacings']
    return np.array(speeds), at_key


def test_the_dial_runs_from_the_exact_arrival_through_the_lively_one_to_equation_4_alone():
    exact, lively, paper = arr.Dial(0.0), arr.Dial(0.5), arr.Dial(1.0)
    assert (exact.ease, exact.arrive, exact.pose_lead, exact.strength) == (1.0, arr.ARRIVE_AT_REST, 2.0, 1.0)
    assert (lively.ease, lively.arrive, lively.strength) == (arr.LIVELY_EASE, arr.LIVELY_ARRIVE, 1.0)
    assert (paper.ease, paper.strength, paper.pose_lead) == (1.0, 0.0, 1.0)
    dials = [arr.Dial(d) for d in np.linspace(0.0, 1.0, 21)]
    assert all(a.arrive >= b.arrive and a.lively <= b.lively and a.strength >= b.strength
               for a, b in zip(dials, dials[1:]))


def numpy_coast(error, u, gap, share):
    toward = gap / np.linalg.norm(gap)
    along = error @ toward
    return error - share * along * toward if along < 0 and u @ toward > 0 else error


def test_coasting_leaves_only_the_braking_of_a_body_on_its_way_and_matches_numpy(rng):
    for _ in range(200):
        error, u, gap = rng.normal(size=(3, 3))
        share = rng.uniform()
        assert np.allclose(ctl._coast(error, u, gap, share), numpy_coast(error, u, gap, share), atol=1e-14)
    gap, u = np.array([0.0, 0.0, -0.2]), np.array([0.1, 0.0, -1.5])  # falling toward a keyframe below
    error = np.array([-0.1, 0.0, 1.1])  # the aim asks for a slower fall and no drift
    assert np.allclose(ctl._coast(error, u, gap, 1.0), [-0.1, 0.0, 0.0])  # the drift is still taken off
    assert np.allclose(ctl._coast(error, -u, gap, 1.0), error)  # moving away: steered in full
    assert np.allclose(ctl._coast(error, u, np.zeros(3), 1.0), error)


def test_liveliness_1_is_equation_4_alone_frame_for_frame():
    one, paper = quick(1.0), quick(arrival='paper')
    for _ in range(36):
        one.step()
        paper.step()
    assert one.control.arrival is None
    assert np.array_equal(one.state.x, paper.state.x) and np.array_equal(one.state.v, paper.state.v)


def test_the_lively_default_keeps_the_fall_and_still_arrives_on_time():
    """On the small ball: liveliness 0.5 arrives within a quarter spacing, as 0 does, with a motion before the
    keyframe that overlaps the free body's more (solver.character.motion_kept) than the exact arrival's; 1
    (equation 4) misses the star by more."""
    free, _ = run(quick(0.0, method='none'), 30)
    found = {}
    for dial in (0.0, 0.5, 1.0):
        speeds, at_key = run(quick(dial), 30)
        found[dial] = (at_key, character.motion_kept(speeds, free))
    assert found[0.0][0] < 0.25 and found[0.5][0] < 0.25 < found[1.0][0], found
    assert found[0.5][1] > found[0.0][1] + 0.1, found


@pytest.mark.parametrize('value, words', [(1.5, 'out of range [0, 1]'), (-0.1, 'out of range [0, 1]'),
                                          (float('nan'), 'finite'), (float('inf'), 'finite'),
                                          ('lively', 'a number')])
def test_a_bad_dial_is_refused_with_its_range_and_changes_nothing(value, words):
    data = demanding_scene([])
    data['control']['liveliness'] = value
    with pytest.raises(SceneError, match='control.liveliness') as err:
        scene_from_dict(data, source='<test>')
    assert words in str(err.value)
    sim = quick(0.5)
    run_steps(sim, 3)
    with pytest.raises(SceneError, match=re.escape(words)):
        sim.set_control(liveliness=value)
    assert sim.control_settings(['liveliness']) == {'liveliness': 0.5}
    assert sim.control.arrival.dial.liveliness == 0.5


def test_a_live_change_of_the_dial_goes_on_with_the_keyframe_under_way():
    """The segment is not started again (no new pairing, equation 4's progress still counted from its start);
    the next substep steers at the new setting. Any other change starts the segment again."""
    sim = quick(0.0)
    run_steps(sim, 20)
    segment, targets = sim.control.current, sim.control.targets.copy()
    sim.set_control(liveliness=0.5)
    assert sim.control.arrival.dial.lively == 1.0
    frame = sim.step()
    assert sim.control.current is segment and np.array_equal(sim.control.targets, targets)
    assert not [e for e in frame.events if e.kind == 'keyframe_started']
    assert sim.control._ramp_power is not None
    sim.set_control(liveliness=1.0)
    assert sim.control.arrival is None and sim.control.current is segment
    assert sim.control._ramp_power is None  # chosen again at the next substep: equation 4's s^2 ramp at most
    sim.step()
    assert sim.control._ramp_power in (ctl.RAMP_POWER, 0.0)
    sim.set_control(speed=0.3)
    frame = sim.step()
    assert [e.kind for e in frame.events if e.kind == 'keyframe_started'] == ['keyframe_started']


@pytest.mark.parametrize('x, want', [(0.0, 2.0 * arr.LIVELY_EASE), (0.3, ctl.RAMP_POWER), (0.55, 0.0)])
def test_an_eased_pose_ramp_falls_back_to_s2_and_then_to_full_gain_when_the_move_needs_the_time(x, want):
    """The star on the floor below the ball (a short move: eased), 30 cm to the side (too far for s^4's share of
    the segment at the control's bounds, not for s^2's) and 55 cm (too far for s^2 too: full gain at once)."""
    sim = quick(0.5)
    sim.remove_keyframe('star')
    sim.add_keyframe(Keyframe('side', 'config/meshes/star.stl', time=0.5, position=(x, 0.0, 0.02), fit_volume=True))
    sim.step()
    assert sim.control._ramp_power == want


def test_the_easing_is_fitted_to_the_work_left_without_a_jump_and_never_eased_again():
    """_fit_easing: work that fits s^2's share of the time left changes nothing; more lowers the exponent to what
    fits (at least 1), the reference's progress going on from where it was (continuous, rising to 1), the eased
    pose ramp with it; less work later never raises it again; late in the window, or at liveliness 0, nothing."""
    sim = quick(0.5)
    run_steps(sim, 6)
    c = sim.control
    seg, ease = c.current, c.arrival.dial.ease
    remaining = seg.t_key - sim.state.time
    c._fit_easing(seg, 0.99 * remaining / (ease + 1.0))
    assert c._eased is None
    power = c._ramp_power
    assert power == ctl.RAMP_POWER * ease  # the star below the ball: the eased pose ramp
    c._fit_easing(seg, remaining / 2.5)  # fits s^1.5
    s1 = c._progress(0.0)
    assert c._eased == pytest.approx((s1, s1 ** ease, 1.5)) and c._ramp_power == pytest.approx(ctl.RAMP_POWER * 1.5)
    s = np.linspace(s1, 1.0, 101)
    p = np.array([c._eased_progress(v) for v in s])
    assert p[0] == pytest.approx(s1 ** ease) and p[-1] == pytest.approx(1.0) and (np.diff(p) > 0).all()
    c._fit_easing(seg, remaining / 10.0)  # less work: the easing stays as fitted
    assert c._eased[2] == pytest.approx(1.5)
    c._fit_easing(seg, remaining)  # far more: equation 4's own progress, never under it
    assert c._eased[2] == 1.0
    late = quick(0.5)
    run_steps(late, 26)  # 0.07 s before the star's time: past halfway through the window
    assert late.control.arrival.ramp(late.control.current.t_key - late.state.time) > ctl.LATE_RAMP
    late.control._fit_easing(late.control.current, 10.0)
    assert late.control._eased is None
    exact = quick(0.0)
    run_steps(exact, 6)
    exact.control._fit_easing(exact.control.current, 10.0)
    assert exact.control._eased is None


@pytest.mark.parametrize('liveliness', [0.0, 0.5, 0.75])
def test_in_the_window_the_pose_lag_is_kept_a_share_of_the_time_left(liveliness):
    """_pose_gain: before the window pose_time's gain ramped in as s^k alone; in it, never under a lag of the
    time left over POSE_FIT (even under pose_time, up to all of the error), as much as the on-time steering acts
    (half of it at 0.75; at 1 there is no window, equation 4 alone)."""
    from solver.rates import share_of_time
    sim = quick(liveliness)
    run_steps(sim, 3)
    c, h = sim.control, 0.5 * sim.dt
    strength = c.arrival.dial.strength
    ramped = share_of_time(h, c.params.pose_time) * c._progress(h) ** c._ramp_power
    assert c._pose_gain(h, 0.05, 0.0) == ramped  # before the window: the ramp as it was
    assert c._pose_gain(h, 1e3, 0.3) == ramped  # all the time in the world: the floor is under it
    for remaining in (0.2, 0.05, 0.005):
        floor = -np.expm1(-h * ctl.POSE_FIT / remaining)
        assert c._pose_gain(h, remaining, 0.3) == pytest.approx(max(ramped, floor * strength))
    assert c._pose_gain(h, 0.005, 0.3) > share_of_time(h, c.params.pose_time) * strength  # lag under pose_time
    assert c._pose_gain(h, 0.0, 1.0) == ramped  # at its time and after: the aim does the rest
