"""Keyframes sampled and paired elsewhere (the node's mesh worker): the segment waits for the pairing,
the pairing follows the particles through reorderings, and a late one is said, never skipped. (The
first step's pairing stays in the step; these keyframes come after it.)"""
import numpy as np
import pytest
from simhelpers import FLOOR, reached, run_steps, scene

from solver.keyframes.correspondence import correspond
from solver.keyframes.keyframe import Keyframe
from solver.keyframes.sampling import Limits, sample_keyframe
from solver.simulation import Simulation

STAR = 'config/meshes/star.stl'
BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.06], 'radius': 0.03}]
SLIME = {'gravity': {}, 'sph': {}, 'shape_matching': {'lag_time': 0.1, 'response_time': 0.0189824}, 'boundary': FLOOR}


def started(frame):
    return [e for e in frame.events if e.kind == 'keyframe_started']


class SlowPairing:
    """Pairs at once, but says done only after `polls` done() calls; remembers what it was asked."""

    def __init__(self, polls):
        self.polls, self.asked = polls, []

    def __call__(self, source, target, principal):
        pairing = self

        class Job:
            left = pairing.polls
            perm = correspond(source, target, principal=principal)

            def done(self):
                self.left -= 1
                return self.left < 0

            def result(self):
                return self.perm

        job = Job()
        self.asked.append((target.copy(), job.perm, self.sim.state.ids.copy()))  # ids: the order of `source`
        return job


def remote_sim(pairing, step, reorder_every=1):
    sim = Simulation(scene(BALL, SLIME, alpha=0.2, control={'method': 'reference'}, reorder_every=reorder_every))
    sim.step()  # running: a keyframe now is paired by the service, if there is one
    sim.control_pairing(pairing)
    if pairing is not None:
        pairing.sim = sim
    kf = Keyframe('star', STAR, step=step, position=(0.0, 0.0, 0.03), fit_volume=True)
    sampled = sample_keyframe(kf, sim.model.count, sim.model.spacing, Limits())
    sim.add_keyframe(kf, sampled)
    return sim


def test_the_segment_starts_when_the_pairing_is_back_with_each_particle_paired_as_asked():
    pairing = SlowPairing(polls=4)
    sim = remote_sim(pairing, step=60)
    assert not started(sim.step()) and len(pairing.asked) == 1  # asked, not started
    for _ in range(4):  # polled in each: not done yet
        assert not started(sim.step())
    frame = sim.step()  # the fifth poll says done
    (event,) = started(frame)
    assert event.id == 'star' and sim.control.current.t0 == frame.time - sim.dt  # t0: the step it began
    world, perm, ids_at_request = pairing.asked[0]
    expected = np.empty_like(world)
    expected[ids_at_request] = world[perm]       # step-0 particle id -> its keyframe particle, as asked
    assert not np.array_equal(sim.state.ids, ids_at_request)  # six reorderings in between
    assert np.allclose(event.targets, expected, rtol=0, atol=1e-7)  # the state is float32


def test_remote_pairing_reaches_the_keyframe_as_well_as_pairing_in_the_step():
    def final_rms(pairing):
        sim = remote_sim(pairing, step=120, reorder_every=25)
        return reached(run_steps(sim, 120)[1])[0]['rms']

    inline = final_rms(None)  # no pairing service: paired in the step
    assert final_rms(SlowPairing(polls=3)) < 1.2 * inline


def test_a_pairing_back_after_the_target_time_is_a_notice_not_a_silent_skip():
    sim = remote_sim(SlowPairing(polls=10), step=6)
    _, events = run_steps(sim, 12)
    late = [e for e in events if e.kind == 'keyframe_late']
    assert len(late) == 1 and late[0].id == 'star' and late[0].target_time == pytest.approx(6 * sim.dt)
    assert [e.id for e in events if e.kind == 'keyframe_started'] == ['star']  # it still started


def test_a_keyframe_removed_while_its_pairing_runs_never_starts():
    sim = remote_sim(SlowPairing(polls=5), step=60)
    sim.step()
    sim.remove_keyframe('star')
    _, events = run_steps(sim, 10)
    assert events == [] and sim.control.current is None


def test_a_scene_keyframe_starting_after_another_is_paired_by_the_service_too():
    """The default scene's star, after a keyframe from outside was reached: no pairing in the step."""
    pairing = SlowPairing(polls=2)
    sim = Simulation(scene(BALL, SLIME, alpha=0.2, control={'method': 'reference'},
                           keyframes=[{'id': 'torus', 'mesh': 'config/meshes/torus.stl', 'step': 30,
                                       'fit_volume': True, 'position': [0.0, 0.0, 0.03]}]))
    sim.control_pairing(pairing)
    first = sim.step()  # the first step pairs the scene's torus in the step, before anything is published
    assert not pairing.asked and [e.id for e in started(first)] == ['torus']
    pairing.sim = sim
    kf = Keyframe('star', STAR, step=10, position=(0.0, 0.0, 0.03), fit_volume=True)
    sim.add_keyframe(kf, sample_keyframe(kf, sim.model.count, sim.model.spacing, Limits()))
    _, events = run_steps(sim, 30)
    assert len(pairing.asked) == 2  # the star, then the torus again after the star was reached
    assert [e.id for e in events if e.kind == 'keyframe_started'] == ['star', 'torus']
