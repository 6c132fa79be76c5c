"""The study on the material (bench/material_study.py): its points change one factor of the default scene at a
time and each is a valid scene with that factor where it belongs, the converged run is the explicit reference
refined, the frontier is what brute force says, and a quick run end to end writes its tables and figure."""
import csv
import importlib.util
import itertools
import math
import os
import subprocess
import sys

import pytest

from solver.scene import load_scene, scene_from_dict

SPEC = importlib.util.spec_from_file_location('material_study', os.path.join('bench', 'material_study.py'))
study = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(study)


def test_each_point_is_the_default_scene_with_one_factor_changed_where_it_acts():
    bases = study.base_scenes(quick=False)
    default = study.default_setting(bases[0])
    pts = study.points(study.FACTORS, default)
    settings = [tuple(sorted(s.items())) for _, s in pts]
    assert len(settings) == len(set(settings)) and pts[0] == ('default', default)
    for factor, setting in pts:
        assert all(setting[k] == v for k, v in default.items() if k != factor)
        scene = scene_from_dict(study.scene_data(setting, default, bases, (0.002, 0.0, -0.001)), base_dir='.')
        spacing = load_scene(study.DEFAULT_SCENE, setting['quality']).spacing if factor == 'quality' else \
            setting['spacing']  # a preset's own: fast's is coarser
        assert scene.spacing == spacing and scene.time.dt == pytest.approx(setting['dt'])
        assert scene.bodies[0].center[0] == pytest.approx(0.002)
        assert scene.control.liveliness == setting['liveliness']
        assert scene.effects['shape_matching'].rotation_iterations == setting['rotation_iterations']
        assert scene.effects['sph'].sound_speed == setting['sound_speed']
        if factor == 'quality':  # the default scene's file at another preset, as a user gets it
            preset = load_scene(study.DEFAULT_SCENE, setting['quality'])
            assert scene.time == preset.time and scene.control == preset.control
        elif setting['integrator'] == 'sweeps':
            assert scene.time.sweeps == setting['sweeps']
            substep = setting['dt'] / scene.time.substeps  # dt's points keep the default's substep
            assert substep == pytest.approx(default['dt'] / setting['substeps'] if factor != 'dt'
                                            else default['dt'] / default['substeps'])
        else:
            assert scene.time.integrator == 'explicit' and scene.time.adaptive is not None


def test_the_converged_run_is_the_explicit_reference_with_four_times_finer_limits():
    bases = study.base_scenes(quick=False)
    default = study.default_setting(bases[0])
    scene = scene_from_dict(study.scene_data(default, default, bases, (0, 0, 0), 0.0079), base_dir='.')
    explicit = scene_from_dict(study.scene_data({**default, 'integrator': 'explicit'}, default, bases, (0, 0, 0)),
                               base_dir='.')
    assert scene.time.integrator == 'explicit' and scene.spacing == 0.0079 and scene.time.substeps == 4
    assert scene.time.adaptive.cfl == pytest.approx(explicit.time.adaptive.cfl / 4)
    assert scene.time.adaptive.sound == pytest.approx(explicit.time.adaptive.sound / 4)


def test_the_frontier_is_what_brute_force_says(rng):
    for _ in range(20):
        rows = [{'ms_per_sixtieth': float(c), 'material_error': float(e)} for c, e in rng.integers(1, 8, size=(25, 2))]
        dominated = {i for i, j in itertools.permutations(range(len(rows)), 2)
                     if all(rows[j][k] <= rows[i][k] for k in rows[i]) and any(rows[j][k] < rows[i][k] for k in rows[i])}
        front = study.frontier(rows)
        values = lambda idx: {tuple(rows[i].values()) for i in idx}  # noqa: E731 (a point twice is one step)
        assert values(front) == values(set(range(len(rows))) - dominated) and len(front) == len(values(front))
        assert [rows[i]['ms_per_sixtieth'] for i in front] == sorted(rows[i]['ms_per_sixtieth'] for i in front)


def test_the_frontier_steps_only_by_more_than_the_spread_over_starts(rng):
    """With spreads, the frontier keeps the brute-force front's points whose error is below the last one kept by
    more than either's spread; each point it leaves out is within that of the one kept before it."""
    for _ in range(20):
        rows = [{'ms_per_sixtieth': float(c), 'material_error': float(e), 'material_error_spread': float(w)}
                for c, e, w in zip(rng.permutation(40)[:15], rng.uniform(0, 10, 15), rng.uniform(0, 3, 15))]
        plain = [{k: r[k] for k in ('ms_per_sixtieth', 'material_error')} for r in rows]
        front, pareto = study.frontier(rows), study.frontier(plain)
        assert set(front) <= set(pareto) and front[0] == pareto[0]
        for a, b in zip(front, front[1:]):
            gap = rows[a]['material_error'] - rows[b]['material_error']
            assert gap > max(rows[a]['material_error_spread'], rows[b]['material_error_spread'])
        for i in set(pareto) - set(front):
            before = max((k for k in front if rows[k]['ms_per_sixtieth'] < rows[i]['ms_per_sixtieth']),
                         key=lambda k: rows[k]['ms_per_sixtieth'])
            gap = rows[before]['material_error'] - rows[i]['material_error']
            assert gap <= max(rows[before]['material_error_spread'], rows[i]['material_error_spread'])


@pytest.mark.slow
def test_a_quick_study_measures_every_point_against_its_converged_run(tmp_path):
    run = subprocess.run([sys.executable, 'bench/material_study.py', '--quick', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout + run.stderr
    rows = list(csv.DictReader((tmp_path / 'material.csv').open()))
    assert [r['point'] for r in rows] == ['default', 'integrator explicit', 'sweeps 2', 'quality fast']
    for r in rows:
        errors = {k: float(r[k]) for k in study.ERRORS}
        coarser = r['point'] == 'quality fast'  # other particles: no shape to compare, by particle
        assert all((math.isnan(v) if coarser and 'shape' in k else math.isfinite(v) and v >= 0.0)
                   for k, v in errors.items()), r
        assert float(r['material_error']) == pytest.approx(max(errors[f'{h}_error'] for h in study.HEIGHTS))
        assert float(r['ms_per_step']) > 0 and float(r['budget']) == pytest.approx(
            float(r['particles']) * 1e3 * float(study.default_setting(study.base_scenes(True)[0])['dt'])
            / float(r['ms_per_step']), rel=1e-6)
    assert (tmp_path / 'material.png').stat().st_size > 10_000
    assert len(list(csv.DictReader((tmp_path / 'material_runs.csv').open()))) == 4
