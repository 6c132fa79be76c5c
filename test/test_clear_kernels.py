"""scripts/clear_kernels.py: why the solver's cache is cleared when a file changes, and that it is cleared
where numba keeps it."""
import importlib.util
import os
import subprocess
import sys
import textwrap

from numba.core.caching import _CacheLocator

CALLER = '''
from numba import njit
from callee import value

@njit(cache=True)
def twice():
    return 2 * value()

print(twice())
'''


def clear_module():
    spec = importlib.util.spec_from_file_location('clear_kernels', 'scripts/clear_kernels.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(folder, env=None):
    out = subprocess.run([sys.executable, 'caller.py'], cwd=folder, capture_output=True, text=True, timeout=300,
                         env={**os.environ, **(env or {})})
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_a_cached_kernel_keeps_a_changed_callee_of_another_file_until_the_cache_is_cleared(tmp_path):
    """numba's own behaviour, which the Makefile works around: the caller's cache is checked against the
    caller's file only. Cleared, the changed callee is compiled in."""
    (tmp_path / 'caller.py').write_text(CALLER)
    callee = tmp_path / 'callee.py'
    callee.write_text('from numba import njit\n\n@njit(cache=True)\ndef value():\n    return 1\n')
    assert run(tmp_path) == '2'
    callee.write_text('from numba import njit\n\n@njit(cache=True)\ndef value():\n    return 5\n')
    assert run(tmp_path) == '2'  # stale: the old callee, from the caller's cache
    assert clear_module().clear_cache(str(tmp_path)) >= 2
    assert run(tmp_path) == '10'


def test_the_cache_below_numba_cache_dir_is_found_as_numba_names_it(tmp_path, monkeypatch):
    source = tmp_path / 'pkg' / 'mod.py'
    source.parent.mkdir()
    source.write_text(textwrap.dedent('''
        from numba import njit

        @njit(cache=True)
        def f():
            return 3
        print(f())
    '''))
    cache = tmp_path / 'cache'
    out = subprocess.run([sys.executable, str(source)], capture_output=True, text=True, timeout=300,
                         env={**os.environ, 'NUMBA_CACHE_DIR': str(cache)})
    assert out.stdout.strip() == '3', out.stderr
    module = clear_module()
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(cache))
    folders = module.cache_folders(str(source))
    assert folders[1] == os.path.join(str(cache), _CacheLocator.get_suitable_cache_subpath(str(source)))
    cached = [f for f in os.listdir(folders[1]) if f.endswith(('.nbi', '.nbc'))]
    assert len(cached) >= 2
    assert module.clear_cache(str(source.parent)) == len(cached)
    assert not [f for f in os.listdir(folders[1]) if f.endswith(('.nbi', '.nbc'))]
