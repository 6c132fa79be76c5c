"""Every ROS test run gets its own random ROS_DOMAIN_ID and localhost-only
discovery (set before rclpy loads), so parallel runs and other machines never
cross-talk; child processes inherit both. Fixtures: `ros` (a listener node)
and `sim_node` (starts the node on the small scene of rosgraph.py)."""
import os
import random
import signal
import subprocess
import sys
import time

import pytest

os.environ['ROS_DOMAIN_ID'] = str(random.Random(os.getpid() ^ time.time_ns()).randrange(1, 101))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'


@pytest.fixture(scope='module')
def ros_context():
    import rclpy  # after the environment above is set
    rclpy.init()
    yield
    rclpy.shutdown()


@pytest.fixture
def ros(ros_context):
    """A listener node per test: its subscriptions and latched publishers end with the test."""
    import rclpy
    node = rclpy.create_node('slime_test_listener')
    yield node
    node.destroy_node()


@pytest.fixture
def sim_node(tmp_path):
    scene = tmp_path / 'small.yaml'
    from rosgraph import SMALL
    scene.write_text(SMALL)
    procs = []

    def start(*params, rtf='0.5', text=None):
        """sim_node on the small scene (or the scene `text`); later params override earlier ones."""
        if text is not None:
            scene.write_text(text)
        args = [sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={scene}',
                '-p', f'real_time_factor:={rtf}', '-p', f'summary_path:={tmp_path / "summary.json"}',
                '-p', 'status_every:=10']
        for p in params:
            args += ['-p', p]
        proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
