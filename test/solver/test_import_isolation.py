"""The solver must run without ROS or recorders: importing all of it pulls in none; and no two of its
modules import each other, directly or through others."""
import pkgutil
import subprocess
import sys

from importgraph import cycles, import_graph, imported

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


def test_no_solver_module_imports_one_that_imports_it_back():
    assert cycles(import_graph('solver')) == []  # lazy imports inside functions count too


def test_the_cycle_check_finds_a_cycle_direct_or_through_others():
    known = {'solver.a', 'solver.b', 'solver.c'}
    graph = {'solver.a': imported('from .b import f', 'solver.a', known),
             'solver.b': imported('def g():\n    from solver import c', 'solver.b', known),
             'solver.c': imported('from . import a', 'solver.c', known)}
    assert cycles(graph) == [['solver.a', 'solver.b', 'solver.c', 'solver.a']]
    assert cycles({'solver.a': {'solver.b'}, 'solver.b': {'solver.a'}}) == [['solver.a', 'solver.b', 'solver.a']]
