"""The node's estimate before it builds: in the started status (particles equal to those built), a scene over
max_memory refused at once naming the figures (never allocated), and a set-up stage over a second told on
~/status while the node builds."""
import json
import signal
import subprocess
import sys
import time

from std_msgs.msg import String

from rosgraph import Inbox, spin_until, statuses
from slime_ros.topics.outputs import LATCHED


def test_started_tells_the_estimate_and_its_particles_are_those_built(ros, sim_node, tmp_path):
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    proc = sim_node()
    assert spin_until(ros, lambda: statuses(status, 'started'))
    started = statuses(status, 'started')[0]
    estimate = started['estimate']
    assert estimate['particles'] == started['particles'] and estimate['particles_exact']
    assert estimate['bytes'] > sum(estimate['fixed_bytes'].values()) > 0 and estimate['bytes_per_particle'] > 100
    assert estimate['ms_per_step'] > 0
    assert spin_until(ros, lambda: statuses(status, 'running'))  # spinning: a SIGINT before is "stopped before
    proc.send_signal(signal.SIGINT)                               # the first step", with no summary
    assert proc.wait(timeout=60) == 0, proc.stderr.read()
    assert json.loads((tmp_path / 'summary.json').read_text())['estimate'] == estimate  # and the summary keeps it


def test_a_scene_over_max_memory_is_refused_at_once_with_the_figures(tmp_path):
    """The default ball at 1.2 mm: 5.8 million particles, about 11 GiB, under a 4G limit."""
    scene = tmp_path / 'fine.yaml'
    text = open('config/scenes/default.yaml').read().replace('spacing: 0.01\n', 'spacing: 0.0012\n')
    scene.write_text(text.replace('../meshes/', f'{__import__("os").path.abspath("config/meshes")}/'))
    began = time.monotonic()
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={scene}',
                          '-p', 'max_memory:=4G'], capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
    assert 'particles at spacing 0.0012 m need about' in out.stderr and 'limit of 4.00 GiB' in out.stderr
    assert 'raise the max_memory parameter' in out.stderr
    assert time.monotonic() - began < 30  # the interpreter and rclpy start; nothing is built


def test_a_bad_max_memory_is_refused_naming_the_form(tmp_path):
    out = subprocess.run([sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', 'max_memory:=lots'],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2 and "max_memory: 'lots' is not an amount of memory" in out.stderr, out.stderr


def test_a_long_set_up_is_told_on_status_while_it_runs(ros, sim_node, tmp_path):
    """A keyframe of the scene filled for 125k particles takes seconds: setting_up lines name it meanwhile."""
    status = Inbox(ros, String, '/slime_sim/status', LATCHED)
    star = __import__('os').path.abspath('config/meshes/star.stl')
    sim_node(text=f"""name: long set-up
spacing: 0.004
bodies: [{{shape: box, center: [0, 0, 0.1], size: [0.2, 0.2, 0.2]}}]
time: {{dt: 0.002}}
effects: {{gravity: {{}}, boundary: {{box: {{min: [-0.5, -0.5, 0], max: [0.5, 0.5, 1]}}}}}}
keyframes: [{{id: star, mesh: {star}, time: 5.0, fit_volume: true}}]
control: {{method: direct}}
""")
    assert spin_until(ros, lambda: statuses(status, 'started'), 120)
    told = statuses(status, 'setting_up')
    assert told and any("keyframe 'star'" in t['stage'] for t in told), told
    assert all(t['seconds'] >= 1.0 and t['done'] >= 0 and 'total' in t for t in told)
