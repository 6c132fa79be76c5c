"""Compile every numba kernel the project runs into numba's cache, once, at set-up (`make .venv/.kernels`
runs it): a tiny copy of each shipped scene stepped as the node's warm-up steps it (its effects',
colliders' and keyframes' kernels), the surface and the depth camera on one of them, and the mesh
worker's kernels (sampling and pairing). A fresh clone's first `make run`, first node and first keyframe then load kernels instead of
compiling them, and report the rate a second run reports.

    python scripts/compile_kernels.py [SCENE ...]      # default: config/scenes/*.yaml

The kernels are cached where numba caches them (NUMBA_CACHE_DIR, else beside their sources), for the
processor of this machine. numba checks a cached kernel against its own file only, so a kernel calling a
changed function of another file would load the old code: the Makefile clears the solver's cache
(scripts/clear_kernels.py) and runs this script again whenever a file of solver/ changes."""
import glob
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from solver.keyframes.worker import load_kernels  # noqa: E402
from solver.scene import load_scene  # noqa: E402
from solver.simulation import tiny_copy  # noqa: E402
from solver.surface.views import Views  # noqa: E402

CAMERA = os.path.join(ROOT, 'config', 'cameras', 'front.yaml')


def main(argv):
    scenes = argv or sorted(glob.glob(os.path.join(ROOT, 'config', 'scenes', '*.yaml')))
    began = time.perf_counter()
    for i, path in enumerate(scenes):
        t0 = time.perf_counter()
        sim = tiny_copy(load_scene(path))
        if i == 0:  # the surface and camera kernels do not depend on the scene
            Views(sim.scene, sim.model, 1.0, CAMERA).add(sim.frame())
        print(f'compile_kernels: {os.path.relpath(path, ROOT)} {time.perf_counter() - t0:.1f} s', flush=True)
    t0 = time.perf_counter()
    load_kernels()
    print(f'compile_kernels: mesh worker {time.perf_counter() - t0:.1f} s', flush=True)
    print(f'compile_kernels: {time.perf_counter() - began:.1f} s in all', flush=True)


if __name__ == '__main__':
    main(sys.argv[1:])
