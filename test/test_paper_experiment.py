"""scripts/paper_experiment.py runs end to end and writes what docs/keyframes.md shows; method (ii) arriving on
time reaches every shape and motion of its variants at the keyframe times."""
import csv
import importlib.util
import subprocess
import sys

import numpy as np
import pytest

from solver.frame import KeyframeReached
from solver.scene import load_scene
from solver.simulation import Simulation


def experiment():
    spec = importlib.util.spec_from_file_location('paper_experiment', 'scripts/paper_experiment.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_quick_experiment_writes_csv_and_figures(tmp_path):
    out = subprocess.run([sys.executable, 'scripts/paper_experiment.py', '--quick', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    summary = list(csv.DictReader(open(tmp_path / 'summary.csv')))
    methods = [row['method'] for row in summary]
    assert methods == ['none', 'direct', 'blend 0.1', 'blend 0.3', 'blend 0.5', 'blend 0.7', 'reference',
                       'reference exact', 'reference paper', 'direct k 0.5', 'blend 0.7 k 0.5']
    rms = {row['method']: float(row['rms_spacings']) for row in summary}
    assert rms['reference'] < 0.25 * rms['none']  # the controls do follow the keyframe
    assert max(rms['reference'], rms['reference exact']) < rms['reference paper']  # on time beats equation 4 alone
    motion = {row['method']: float(row['motion_kept']) for row in summary}
    assert motion['none'] == 1.0 and all(0.0 <= m <= 1.0 for m in motion.values())
    rows = list(csv.DictReader(open(tmp_path / 'rms.csv')))
    assert len(rows) == 11 * 48  # 0.5 s and the 0.3 s after at 1/60 s
    for name in ('fig3_rms.png', 'fig4_snapshots.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_an_unknown_variant_is_refused_with_the_valid_ones(tmp_path):
    out = subprocess.run([sys.executable, 'scripts/paper_experiment.py', '--variants', 'cube', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and 'unknown variant(s) cube; choose from: star, torus' in out.stderr


VARIANTS = experiment().variants(load_scene('config/scenes/default.yaml'))


JITTER = 1e-7  # m: a few float32 ulps of a position (3e-8 m at 0.25 m), the size of another processor's rounding


@pytest.mark.slow
@pytest.mark.parametrize('name, seed', [(name, 0) for name in VARIANTS] + [('turn 90', 1), ('turn 90', 2)])
def test_reference_arrives_within_a_quarter_spacing_at_every_keyframe_of_every_variant(name, seed):
    """The default body (10k particles) under the default control: docs/keyframes.md's table, 'reference' rows; the
    case that sat at the edge of the health check once (the 90-degree turn) also from starts jittered by a
    rounding's size, each of which must arrive as surely."""
    scene, _ = VARIANTS[name]
    sim = Simulation(scene)
    if seed:
        sim.state.x += np.random.default_rng(seed).normal(scale=JITTER, size=sim.state.x.shape).astype(np.float32)
    steps = {kf.target_step(sim.dt): kf.id for kf in scene.keyframes}
    reached, events = {}, []
    for _ in range(max(steps)):
        for event in sim.step().events:
            events.append(event)
            if isinstance(event, KeyframeReached):
                reached[event.keyframe] = event.rms_spacings
    assert set(reached) == set(steps.values())
    assert max(reached.values()) < 0.25, reached  # the bound at the default liveliness (0.08-0.19 measured)
    assert not [e for e in events if e.kind in ('keyframe_late', 'keyframe_unreachable', 'warning')], events


@pytest.mark.slow
def test_the_default_dial_keeps_the_slimes_motion_on_the_star():
    """The default scene's liveliness on its star (docs/keyframes.md's frontier): motion kept before the keyframe
    at least 0.8 and jiggle after it at least 0.5 of the uncontrolled body's, as the issue asks, where the exact
    arrival (liveliness 0) keeps less of both."""
    module = experiment()
    scene, seconds = VARIANTS['star']
    free = module.run(scene, 'none', {}, seconds)
    lively = module.measures(module.run(scene, 'reference', {}, seconds), free)
    exact = module.measures(module.run(scene, 'reference', {'liveliness': 0.0}, seconds), free)
    assert lively['motion_kept'] >= 0.8 and lively['jiggle'] >= 0.5, lively
    assert exact['motion_kept'] < lively['motion_kept'] and exact['jiggle'] < lively['jiggle'], exact
