"""scripts/screenshot_rrd.py: the rerun web viewer, in headless Chromium, draws a small recording into a PNG."""
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
import rerun as rr
from PIL import Image

RED, BLUE = [230, 40, 30], [40, 90, 220]
# The cube's corners and its twelve triangles.
CORNERS = np.array([[x, y, z] for x in (-0.5, 0.5) for y in (-0.5, 0.5) for z in (-0.5, 0.5)], np.float32)
FACES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                  [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]], np.uint32)


def small_recording(path):
    """A few red points round a blue box (Mesh3D), written as slime_ros writes its .rrd."""
    rec = rr.RecordingStream('screenshot_test')
    rec.save(str(path))
    points = np.random.default_rng(0).uniform(-1.0, 1.0, (200, 3)).astype(np.float32)
    rec.log('points', rr.Points3D(points, radii=0.03, colors=RED))
    rec.log('box', rr.Mesh3D(vertex_positions=CORNERS, triangle_indices=FACES, albedo_factor=BLUE + [255]))
    rec.flush()
    rec.disconnect()


def script(*args, home):
    """The script, its first-run rerun notice and Chromium's caches written below `home`."""
    return subprocess.run([sys.executable, 'scripts/screenshot_rrd.py', *map(str, args)], capture_output=True,
                          text=True, timeout=300, env=dict(os.environ, HOME=str(home)))


def needs_chromium():
    if shutil.which('chromium') is None:
        pytest.skip('chromium not installed: apt-get install chromium')


@pytest.mark.slow
def test_the_viewer_draws_a_small_recording_into_a_png_of_the_asked_size(tmp_path):
    needs_chromium()
    small_recording(tmp_path / 'small.rrd')
    out = tmp_path / 'small.png'
    done = script(tmp_path / 'small.rrd', out, '--width', 800, '--height', 600, '--settle-seconds', 5,
                  '--wait-seconds', 150, home=tmp_path)
    assert done.returncode == 0, done.stdout + done.stderr
    with Image.open(out) as image:
        assert image.size == (800, 600)
        pixels = np.asarray(image.convert('RGB')).reshape(-1, 3).astype(int)
    assert len(np.unique(pixels, axis=0)) > 50  # the viewer's panels and text, not a blank or single-colour page
    spheres = ((pixels[:, 0] > 150) & (pixels[:, 1] < 90) & (pixels[:, 2] < 90)).sum()  # shaded, reddish
    box = (np.abs(pixels - BLUE).max(axis=1) <= 10).sum()  # its albedo (the viewer's blue highlight is 40, 116, 224)
    assert spheres > 500 and box > 5000, (spheres, box)


@pytest.mark.slow
def test_a_viewer_that_has_not_settled_in_time_fails_and_leaves_its_last_picture(tmp_path):
    needs_chromium()
    small_recording(tmp_path / 'small.rrd')
    out = tmp_path / 'small.png'
    done = script(tmp_path / 'small.rrd', out, '--wait-seconds', 3, '--settle-seconds', 30, home=tmp_path)
    assert done.returncode == 1 and 'had not drawn the recording' in done.stderr, done.stdout + done.stderr
    assert not out.exists()
    with Image.open(f'{out}.last.png') as image:
        assert image.size == (1280, 720)


def test_without_chromium_it_says_how_to_install_it(tmp_path):
    done = script(tmp_path / 'any.rrd', tmp_path / 'any.png', '--chromium', tmp_path / 'no-chromium', home=tmp_path)
    assert done.returncode == 2 and 'apt-get install chromium' in done.stderr
    assert not os.path.exists(tmp_path / 'any.png')
