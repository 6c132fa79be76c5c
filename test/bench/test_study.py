"""The accuracy/time study: its Pareto set and frontier slope against brute force, and a quick run end to end."""
import csv
import importlib.util
import itertools
import os

import pytest
from solver.scene import load_scene
from solver.schema import Params

SPEC = importlib.util.spec_from_file_location('study', os.path.join('bench', 'study.py'))
study = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(study)


def test_pareto_set_is_what_brute_force_says(rng):
    for _ in range(20):
        rows = [{'wall_s_per_sim_s': float(c), 'rms_mm': float(e)}
                for c, e in rng.integers(1, 8, size=(25, 2))]  # integers: ties on purpose
        dominated = {i for i, j in itertools.permutations(range(len(rows)), 2)
                     if all(rows[j][k] <= rows[i][k] for k in rows[i]) and any(rows[j][k] < rows[i][k] for k in rows[i])}
        front = study.pareto(rows)
        assert set(front) == set(range(len(rows))) - dominated
        assert [rows[i]['wall_s_per_sim_s'] for i in front] == sorted(rows[i]['wall_s_per_sim_s'] for i in front)


def test_cost_of_halving_reads_the_frontier_slope():
    rows = [{'wall_s_per_sim_s': 3.0 * e ** -2.0, 'rms_mm': e} for e in (0.5, 1.0, 2.0, 4.0)]
    assert study.cost_of_halving(rows, study.pareto(rows)) == pytest.approx(4.0)  # cost ~ error^-2
    assert study.cost_of_halving(rows[:1], [0]) is None


def test_points_change_one_factor_at_a_time_and_never_repeat():
    pts = study.points(study.SWEEP)
    settings = [tuple(sorted(s.items())) for _, s in pts]
    assert len(settings) == len(set(settings))
    for factor, setting in pts:
        assert all(setting[k] == v for k, v in study.DEFAULTS.items() if k != factor)
    assert sum(1 for _, s in pts if s == study.DEFAULTS) == 1


def test_a_quick_study_reports_what_the_runner_measures_for_the_same_scene(tmp_path):
    """Each row's accuracy is the keyframe result of running its scene through slime-sim's runner, a path
    of its own (runs are deterministic), and the table on disk holds the rows returned."""
    from slime_ros.offline.runner import run
    from solver.simulation import Simulation
    rows, front = study.main(['--quick', '--workers', '1', '--out', str(tmp_path)])
    with open(tmp_path / 'study.csv') as f:
        table = list(csv.DictReader(f))
    assert [float(r['rms_mm']) for r in table] == pytest.approx([r['rms_mm'] for r in rows], rel=1e-12)
    assert front and (tmp_path / 'frontier.png').stat().st_size > 0
    for row in rows[:2]:
        setting = {k: row[k] for k in study.DEFAULTS}
        scene = study.build(setting, 0.06)
        summary, _, _ = run(Simulation(scene), row['steps'], save_every=row['steps'], progress=False)
        hit = summary['keyframes']['reached'][0]
        assert hit['step'] == row['steps']
        assert (row['rms_spacings'], row['chamfer_spacings']) == (hit['rms_spacings'], hit['chamfer_spacings'])


def test_a_setting_changes_only_its_own_keys_and_the_material_stays_in_seconds():
    base = study.build(study.DEFAULTS, 0.05)
    longer = study.build({**study.DEFAULTS, 'dt': 0.0333333, 'substeps': 2}, 0.05)
    assert longer.time.dt == 0.0333333 and base.time.dt == study.DEFAULTS['dt']
    assert longer.effects == base.effects and longer.control == base.control  # the same slime
    assert longer.time.adaptive.sound == base.time.adaptive.sound / 2  # twice the substeps
    assert longer.keyframes[0].time == base.keyframes[0].time == pytest.approx(0.5)
    swept = study.build({**study.DEFAULTS, 'integrator': 'sweeps', 'substeps': 2}, 0.05)
    default = load_scene('config/scenes/default.yaml')
    assert (swept.time.integrator, swept.time.substeps) == ('sweeps', 2 * default.time.substeps)  # of 4.2 ms
    assert swept.time.adaptive.cfl == default.time.adaptive.cfl / 2 and swept.time.adaptive.sound is None
    assert swept.effects == base.effects and swept.time.dt == base.time.dt
    assert swept.control == Params(default.control, method='reference')  # the default's own steering


def test_each_factor_panel_shows_the_default_in_its_place():
    rows = [{'factor': f, **s} for f, s in study.points(study.SWEEP)]
    for factor, values in study.SWEEP.items():
        assert [r[factor] for r in study.panel(rows, factor)] == values
