"""The per-step health check: its kernel against numpy, its report, and what a failure does."""
import numpy as np
import pytest
from simhelpers import scene

from solver.health import NON_FINITE, OK, OUTSIDE, TOO_FAST, UnstableError, _scan, describe
from solver.scene import scene_from_dict
from solver.simulation import Simulation

BOX = {'box': {'min': [-0.1, -0.1, 0.0], 'max': [0.1, 0.1, 0.2]}}
STIFF = {'spacing': 0.01, 'bodies': [{'shape': 'box', 'center': [0, 0, 0.03], 'size': [0.06, 0.06, 0.06]}],
         'time': {'dt': 0.004}, 'effects': {'gravity': {}, 'sph': {'sound_speed': 10.0}, 'boundary': BOX}}


def numpy_flags(x, v, vmax, lo, hi):
    speed2 = np.sum(v.astype(np.float64) ** 2, axis=1)
    finite = np.isfinite(x).all(axis=1) & np.isfinite(speed2)
    flags = np.where(~finite, NON_FINITE, np.where(speed2 > vmax ** 2, TOO_FAST,
                     np.where(((x < lo) | (x > hi)).any(axis=1), OUTSIDE, OK)))
    return flags


def test_scan_flags_match_numpy_and_name_the_worst_particle(rng):
    for trial in range(20):
        n = 500
        x = rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)
        v = rng.normal(size=(n, 3)).astype(np.float32)
        pick = rng.choice(n, size=6, replace=False)
        if trial % 2:
            x[pick[0], 1] = np.nan
            v[pick[1], 2] = np.inf
        v[pick[2]] = [30.0, 0, 0]
        v[pick[3]] = [0, 40.0, 0]
        x[pick[4]] = [0, 0, 5.0]
        lo, hi = np.full(3, -1.5), np.full(3, 1.5)
        flags = np.zeros(n, dtype=np.int8)
        worst, which = _scan(x, v, 20.0 ** 2, lo, hi, flags)
        expected = numpy_flags(x, v, 20.0, lo, hi)
        assert np.array_equal(flags, expected)
        assert worst == expected[expected > 0].min()
        if worst == TOO_FAST:
            assert which == pick[3]  # the fastest of the too-fast ones


def test_fixed_substeps_split_the_step_and_leave_free_fall_exact():
    def fall(substeps):
        sim = Simulation(scene_from_dict({'spacing': 0.01, 'time': {'dt': 0.004, 'substeps': substeps},
                                          'bodies': [{'shape': 'box', 'center': [0, 0, 1], 'size': [0.02] * 3}],
                                          'effects': {'gravity': {}}}))
        z0 = float(sim.state.x[:, 2].mean())
        for _ in range(50):
            frame = sim.step()
        return z0 - float(frame.positions[:, 2].mean()), frame
    t, g = 50 * 0.004, 9.81
    for n in (1, 4):
        drop, frame = fall(n)
        assert frame.substeps == n and frame.time == pytest.approx(t)
        assert drop == pytest.approx(g * t * t / 2 + g * t * (0.004 / n) / 2, rel=1e-4)  # symplectic Euler, h = dt / n


def test_a_healthy_run_never_raises_and_takes_one_substep():
    sim = Simulation(scene([{'shape': 'sphere', 'center': [0, 0, 0.05], 'radius': 0.03}],
                           {'gravity': {}, 'sph': {}, 'boundary': BOX}))
    frames = [sim.step() for _ in range(50)]
    assert all(f.substeps == 1 and f.redone == 0 for f in frames)


def test_a_non_finite_value_is_reported_with_the_effect_that_produced_it():
    sim = Simulation(scene([{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.04, 0.04, 0.04]}],
                           {'gravity': {}, 'sph': {}, 'boundary': BOX}))
    sim.state.v[5] = np.nan  # gravity's dv stays finite; SPH's viscosity (XSPH) reads the neighbours' velocities
    with pytest.raises(UnstableError) as err:
        sim.step()
    report = err.value.report
    assert report['check'] == 'non-finite' and report['effect'] == 'sph' and report['step'] == 1
    assert sim.state.ids[5] in report['particles'] and report['count'] >= 1
    assert "first in sph's velocity change" in str(err.value) and 'lower time.dt' in str(err.value)


def test_a_particle_outside_the_domain_is_a_failure():
    class Leaks(Simulation):
        def _substeps(self, refine):
            super()._substeps(refine)
            self.state.x[3] = [0.0, 0.0, 0.5]  # above the box, past its 2-spacing margin

    sim = Leaks(scene([{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.04, 0.04, 0.04]}],
                      {'gravity': {}, 'boundary': BOX}))
    with pytest.raises(UnstableError, match='outside the domain') as err:
        sim.step()
    assert err.value.report['particles'] == [int(sim.state.ids[3])]
    assert err.value.report['domain'][1][2] == pytest.approx(0.2 + 2 * 0.01)


def test_a_stiff_scene_stops_or_is_saved_by_rolling_back_with_more_substeps():
    fixed = Simulation(scene_from_dict(STIFF))
    with pytest.raises(UnstableError, match='speed over') as err:
        for _ in range(300):
            fixed.step()
    assert err.value.report['substeps'] == 1
    assert err.value.report['effect'] == 'sph'  # the pressure, too stiff for the step
    assert "mostly from sph's velocity change" in str(err.value)
    rolled = Simulation(scene_from_dict({**STIFF, 'guard': {'on_failure': 'rollback'}}))
    redone = 0
    for _ in range(300):
        frame = rolled.step()
        redone += frame.redone
    assert redone > 0 and np.isfinite(frame.positions).all()
    assert frame.fields['speed'].max() < 10 * 0.01 / 0.004


def test_rollback_gives_up_after_max_retries_with_the_last_attempt_in_the_report():
    class AlwaysBad(Simulation):
        def _substeps(self, refine):
            super()._substeps(refine)
            self.state.v[0] = [1e6, 0, 0]

    sim = AlwaysBad(scene([{'shape': 'box', 'center': [0, 0, 0.05], 'size': [0.03, 0.03, 0.03]}],
                          {'gravity': {}}, guard={'on_failure': 'rollback', 'max_retries': 2}))
    x0 = sim.state.x.copy()
    with pytest.raises(UnstableError) as err:
        sim.step()
    assert err.value.report['substeps'] == 4  # tried 1, 2 and 4 substeps
    assert sim.state.step == 1 and np.abs(sim.state.x - x0).max() < 0.01  # each try started from the saved state


def test_the_description_says_which_check_and_what_to_do():
    report = {'step': 9, 'count': 2, 'check': 'speed', 'max_speed_allowed': 25.0, 'effect': None,
              'worst_particle': 4, 'substeps': 1}
    text = describe(report)
    assert text.startswith('step 9: 2 particle(s) speed over 25 m/s') and 'guard.max_speed' in text
