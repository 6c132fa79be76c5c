"""scripts/episodes.py, the example client of docs/sim_node.md, against a running sim_node on
plate_weigh.yaml: episodes of reset, a ball spawned, a keyframe, the plate pushed up and stepped; each
episode the same figures (one thread: a reset episode is the first one bit for bit), the CSV holding them."""
import csv
import os
import signal
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_the_episode_client_runs_identical_episodes_against_the_node(tmp_path):
    env = dict(os.environ, NUMBA_NUM_THREADS='1')
    node = subprocess.Popen([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p',
                             'scene:=config/scenes/plate_weigh.yaml'], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    try:
        out = subprocess.run([sys.executable, 'scripts/episodes.py', '--episodes', '3', '--steps', '30',
                              '--spawn-radius', '0.03', '--keyframe', os.path.abspath('config/meshes/star.stl'),
                              '--keyframe-scale', '0.5', '--keyframe-step', '20', '--csv', str(tmp_path / 'e.csv')],
                             capture_output=True, text=True, timeout=300, env=env)
    finally:
        node.send_signal(signal.SIGINT)
        code = node.wait(timeout=60)
    assert out.returncode == 0, out.stdout + out.stderr
    assert code == 0, node.stderr.read()
    rows = list(csv.DictReader(open(tmp_path / 'e.csv')))
    assert [r['episode'] for r in rows] == ['1', '2', '3']
    for key in ('force_z_n', 'peak_force_z_n', 'kinetic_energy_j', 'rms_m'):
        assert len({r[key] for r in rows}) == 1, (key, rows)
    assert float(rows[0]['peak_force_z_n']) > 9.81  # the plate holds the cube (1 kg) and the ball up
    assert 'episode 3: reset' in out.stdout
