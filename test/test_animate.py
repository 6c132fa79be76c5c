"""scripts/animate.py: a GIF of a run, from its MCAP log (with the keyframe target) or its trajectory."""
import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest
from PIL import Image

from simhelpers import record_keyframed_run


def animate_module():
    spec = importlib.util.spec_from_file_location('animate', 'scripts/animate.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope='module')
def run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('animate')
    return record_keyframed_run(tmp, 24, '--mcap', str(tmp / 'run.mcap'), '--save-every', '4')


def script(*args):
    return subprocess.run([sys.executable, 'scripts/animate.py', *map(str, args)], capture_output=True, text=True,
                          timeout=300)


def test_a_log_becomes_a_gif_of_every_cloud_with_the_target_mesh(run, tmp_path):
    out = tmp_path / 'slime.gif'
    done = script(run / 'run.mcap', out, '--size', '160x120', '--fps', '20')
    assert done.returncode == 0 and '24 frames' in done.stdout, done.stderr
    with Image.open(out) as gif:
        assert gif.n_frames == 24 and gif.size == (160, 120) and gif.info['duration'] == 50
    frames, targets = animate_module().from_log(str(run / 'run.mcap'))
    assert [round(t, 6) for t, _, _ in frames] == [round(0.002 * k, 6) for k in range(1, 25)]
    (when, (vertices, faces)), = targets  # the star from its first step, drawn from the file the marker names
    assert when == pytest.approx(0.002) and len(faces) > 10 and vertices[faces].shape[1:] == (3, 3)


def test_a_log_with_surfaces_animates_each_surface_shaded(tmp_path):
    record_keyframed_run(tmp_path, 24, '--mcap', str(tmp_path / 'run.mcap'), '--surface', '--surface-rate', '100')
    frames, _ = animate_module().from_log(str(tmp_path / 'run.mcap'))
    assert [round(t, 6) for t, _ in frames] == [0.002, 0.01, 0.02, 0.03, 0.04]  # the first step of each 0.01 s
    out = tmp_path / 'surface.gif'
    done = script(tmp_path / 'run.mcap', out, '--size', '160x120')
    assert done.returncode == 0 and '5 frames (surfaces)' in done.stdout, done.stderr
    with Image.open(out) as gif:
        assert gif.n_frames == 5
        shades = len(set(gif.convert('RGB').getdata()))
    assert shades > 20  # lit, not flat


def test_a_face_turned_to_the_light_is_drawn_brighter():
    module = animate_module()
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, -1]], float)
    faces = np.array([[0, 1, 2], [0, 2, 1]])  # the same triangle, facing +z and -z
    colours = np.full((4, 4), 0.8)
    up, down = module.shaded(vertices, faces, colours)[:, :3].sum(axis=1)
    assert up > down and down == pytest.approx(3 * 0.8 * 0.35)  # away from the light: ambient only


def test_a_trajectory_animates_with_speed_from_the_saved_steps(run, tmp_path):
    frames, targets = animate_module().from_trajectory(str(run / 'o' / 'trajectory.npz'))
    data = np.load(run / 'o' / 'trajectory.npz')
    assert len(frames) == len(data['steps']) and targets == []
    (t1, x1, _), (t2, x2, s2) = frames[1], frames[2]
    gap = (data['steps'][2] - data['steps'][1]) * float(data['dt'])
    assert t2 - t1 == pytest.approx(gap)
    assert np.allclose(s2, np.sqrt(((x2 - x1) ** 2).sum(axis=1)) / gap, rtol=1e-5)
    out = tmp_path / 't.gif'
    assert script(run / 'o' / 'trajectory.npz', out, '--size', '96x72').returncode == 0
    with Image.open(out) as gif:
        assert gif.n_frames == len(frames)


def test_what_cannot_be_animated_is_a_clear_error(tmp_path):
    missing = script(tmp_path / 'none.mcap', tmp_path / 'a.gif')
    assert missing.returncode == 2 and 'cannot read' in missing.stderr and 'Traceback' not in missing.stderr
    other = script(tmp_path / 'run.bag', tmp_path / 'a.gif')
    assert other.returncode == 2 and '.mcap log or a .npz trajectory' in other.stderr
    size = script(tmp_path / 'run.mcap', tmp_path / 'a.gif', '--size', 'big')
    assert size.returncode == 2 and 'width x height' in size.stderr


def test_the_readme_animation_is_in_the_repository_and_small():
    path = 'docs/slime.gif'
    assert os.path.getsize(path) < 2_000_000
    with Image.open(path) as gif:
        assert gif.n_frames > 20
