"""The solver must run without ROS or recorders: importing all of it pulls in none."""
import subprocess
import sys

MODULES = ['solver', 'solver.scene', 'solver.simulation', 'solver.metrics', 'solver.effects.sph',
           'solver.effects.shape_matching', 'solver.effects.gravity', 'solver.effects.boundary']


def test_importing_the_solver_imports_no_ros_mcap_or_rerun():
    code = (f'import importlib, sys\n'
            f'for m in {MODULES!r}: importlib.import_module(m)\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "mcap", "mcap_ros2", "rerun"))\n'
            'print(",".join(bad))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ''
