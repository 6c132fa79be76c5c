"""colcon (from PyPI, pinned) builds the package in a fresh workspace, and the
installed sim_node runs after sourcing install/setup.bash, as on a ROS machine."""
import os
import shutil
import subprocess
import sys

import pytest

SMALL = """spacing: 0.01
bodies: [{shape: sphere, center: [0, 0, 0.05], radius: 0.03}]
time: {dt: 0.002}
effects: {gravity: {}, boundary: {box: {min: [-1, -1, 0], max: [1, 1, 1]}}}
"""


@pytest.mark.slow
def test_colcon_build_then_run_the_installed_executable(tmp_path):
    package = tmp_path / 'ws' / 'src' / 'slime_ros'
    files = subprocess.run(['git', 'ls-files'], capture_output=True, text=True, check=True).stdout.split()
    for name in files:
        (package / name).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(name, package / name)
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep + os.environ['PATH'])
    build = subprocess.run(['colcon', 'build', '--base-paths', 'src'], cwd=tmp_path / 'ws', env=env,
                           capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, build.stdout + build.stderr
    installed = tmp_path / 'ws' / 'install' / 'slime_ros'
    assert (installed / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'slime_ros').exists()
    assert (installed / 'share' / 'slime_ros' / 'config' / 'sim_node.yaml').exists()
    scene = tmp_path / 'small.yaml'
    scene.write_text(SMALL)
    script = (f'source {tmp_path}/ws/install/setup.bash && '
              f'{sys.executable} -c "from ament_index_python.packages import get_package_prefix as g; '
              f"print(g('slime_ros'))\" && "
              f'{installed}/lib/slime_ros/sim_node --ros-args -p scene:={scene} -p max_steps:=5 '
              '-p real_time_factor:=0.0')
    run = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.splitlines()[0] == str(installed)
    assert 'sim_node: 5 steps' in run.stdout
