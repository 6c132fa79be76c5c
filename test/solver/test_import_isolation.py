"""The solver must run without ROS or recorders: importing all of it pulls in none."""
import pkgutil
import subprocess
import sys

import solver

MODULES = sorted(m.name for m in pkgutil.walk_packages(solver.__path__, 'solver.'))  # every module, keyframes too


def test_every_solver_module_is_listed():
    assert {'solver.keyframes.worker', 'solver.keyframes.control', 'solver.state', 'solver.blend'} <= set(MODULES)


def test_importing_the_solver_imports_no_ros_mcap_or_rerun():
    code = (f'import importlib, sys\n'
            f'for m in {MODULES!r}: importlib.import_module(m)\n'
            'bad = sorted(m for m in sys.modules if m.split(".")[0] in ("rclpy", "mcap", "mcap_ros2", "rerun"))\n'
            'print(",".join(bad))\n')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ''
