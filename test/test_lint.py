"""No unused imports or names, no undefined names: pyflakes over every Python file we ship."""
import subprocess
import sys


def test_pyflakes_finds_nothing():
    out = subprocess.run([sys.executable, '-m', 'pyflakes', 'solver', 'slime_ros', 'test', 'scripts', 'bench',
                          'setup.py'], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
