"""Clear numba's cached kernels of solver/, beside the sources and in NUMBA_CACHE_DIR (standard library only,
so that the Makefile runs it before either venv exists).

numba checks a cached kernel against its own file only: a kernel calling a changed function of another file
(shape matching's solve, say, after rotation.py changed) would load the old code. The Makefile runs this
whenever a file of solver/ changes, before scripts/compile_kernels.py.

    python3 scripts/clear_kernels.py"""
import glob
import hashlib
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def cache_folders(source):
    """Where numba caches the kernels of `source`: beside it, and below NUMBA_CACHE_DIR when that is set
    (numba.core.caching._CacheLocator.get_suitable_cache_subpath's folder name)."""
    folder = os.path.dirname(os.path.abspath(source))
    folders = [os.path.join(folder, '__pycache__')]
    if os.environ.get('NUMBA_CACHE_DIR'):
        hashed = hashlib.sha1(folder.encode()).hexdigest()
        folders.append(os.path.join(os.environ['NUMBA_CACHE_DIR'], f'{os.path.basename(folder)}_{hashed}'))
    return folders


def clear_cache(root=os.path.join(ROOT, 'solver')):
    """Remove the cached kernels of every module below `root`; returns how many files went."""
    removed = 0
    for source in glob.glob(os.path.join(root, '**', '*.py'), recursive=True):
        stem = os.path.splitext(os.path.basename(source))[0]
        for folder in cache_folders(source):
            for cached in glob.glob(os.path.join(folder, f'{stem}.*.nb[ic]')):
                os.remove(cached)
                removed += 1
    return removed


if __name__ == '__main__':
    print(f'clear_kernels: {clear_cache()} cached kernel files of solver/ removed')
