"""What the slime's surface costs and how good it is: splashsurf (the one slime_ros uses) against marching cubes
over a splatted density grid (scikit-image), on the same frames of the default scene, and the depth camera.

    .venv/bin/python bench/bench_surface.py [--rounds 5] [--csv bench/results/surface.csv]

Frames: the default ball at rest (step 0), the default when it has reached its star keyframe, and two blobs
apart (a torn body). Per method and grid cell: median ms of --rounds reconstructions, faces, closed (every
piece watertight), pieces, enclosed volume over the particles' (N spacing^3), and on the star frame the
distance surface -> star mesh and star mesh -> surface (mean and 95th percentile, spacings). Then the
depth camera of config/cameras/front.yaml (make run's) on the star frame: ms per image. Last, what the node
pays: the default's median ms per step measured in the same run, and the share of the node's time the
surface and camera take at make run's rates (surface_rate and the camera's rate per simulated second).
A benchmark, not a test: compare figures from one run."""
import argparse
import os
import sys
import time

import math

import numpy as np
from numba import njit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402
SCENE = os.path.join(ROOT, 'config/scenes/default.yaml')
CAMERA = os.path.join(ROOT, 'config/cameras/front.yaml')
MAKE_RUN_SURFACE_RATE = 5.0  # surfaces per simulated second in `make run` (the Makefile's SURFACE_RATE)


def splatted_marching_cubes(x, spacing, cell, iso=0.5):
    """Marching cubes (scikit-image) of the particles' density on a grid of `cell` (splatted by the numba
    kernel `splat`); the surface is where the density is `iso` of the rest density. Padded so every piece is
    closed."""
    lo, shape, reach = splat_grid(x, spacing, cell)
    grid = np.zeros(shape, np.float64)
    splat(x, lo, cell, spacing, reach, grid)
    return marched(grid, lo, cell, iso * grid.max())


def splat_grid(x, spacing, cell):
    """(lower corner, shape, reach in cells) of the grid that holds every particle's kernel (support 2
    spacings) with a cell to spare on each side."""
    support = 2.0 * spacing
    lo = x.min(axis=0) - support - cell
    shape = tuple(int(n) for n in np.ceil((x.max(axis=0) + support + cell - lo) / cell).astype(int) + 1)
    return lo, shape, int(np.ceil(support / cell))


@njit(cache=True)
def splat(x, lo, cell, spacing, reach, grid):
    """grid += each particle's cubic-spline kernel (support 2 spacings) at the nodes within `reach` cells of the
    node nearest it. Serial: particles share nodes."""
    h = spacing
    for i in range(x.shape[0]):
        home = [int(round((x[i, k] - lo[k]) / cell)) for k in range(3)]
        for a in range(home[0] - reach, home[0] + reach + 1):
            for b in range(home[1] - reach, home[1] + reach + 1):
                for c in range(home[2] - reach, home[2] + reach + 1):
                    d0, d1, d2 = lo[0] + a * cell - x[i, 0], lo[1] + b * cell - x[i, 1], lo[2] + c * cell - x[i, 2]
                    q = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) / h
                    if q < 1.0:
                        grid[a, b, c] += 1.0 - 1.5 * q * q + 0.75 * q * q * q
                    elif q < 2.0:
                        grid[a, b, c] += 0.25 * (2.0 - q) ** 3


def marched(grid, lo, cell, level):
    from skimage.measure import marching_cubes
    vertices, faces, _, _ = marching_cubes(grid, level, spacing=(cell,) * 3)
    return vertices + lo, faces[:, ::-1].astype(np.uint32)  # outward normals


def splat_density(x, spacing, cell):
    """splat's grid in plain numpy (np.add.at, slow): its reference."""
    lo, shape, reach = splat_grid(x, spacing, cell)
    grid = np.zeros(shape, np.float64)
    offsets = np.stack(np.meshgrid(*[np.arange(-reach, reach + 1)] * 3, indexing='ij'), -1).reshape(-1, 3)
    home = np.rint((x - lo) / cell).astype(int)
    h = spacing
    for off in offsets:
        node = home + off
        q = np.linalg.norm(lo + node * cell - x, axis=1) / h
        w = np.where(q < 1, 1 - 1.5 * q ** 2 + 0.75 * q ** 3, np.where(q < 2, 0.25 * (2 - q) ** 3, 0.0))
        np.add.at(grid, tuple(node.T), w)
    return grid


def quality(vertices, faces, count, spacing, star=None):
    import trimesh
    from solver.surface.reconstruct import pieces_of
    piece = pieces_of(np.asarray(faces), len(vertices))
    parts = [trimesh.Trimesh(vertices, faces[piece == k], process=False) for k in range(piece.max() + 1)]
    out = {'faces': len(faces), 'closed': all(p.is_watertight for p in parts), 'pieces': len(parts),
           'volume ratio': sum(p.volume for p in parts) / (count * spacing ** 3)}
    if star is not None:  # both surfaces sampled densely (~0.3 mm apart): distances between surfaces, not vertices
        from scipy.spatial import cKDTree
        on_star, _ = trimesh.sample.sample_surface(star, 300000, seed=1)
        on_it, _ = trimesh.sample.sample_surface(trimesh.Trimesh(vertices, faces, process=False), 300000, seed=2)
        to_mesh = cKDTree(on_star).query(on_it[::10])[0] / spacing
        to_surface = cKDTree(on_it).query(on_star[::10])[0] / spacing
        out.update({'to star mean': float(to_mesh.mean()), 'to star p95': float(np.percentile(to_mesh, 95)),
                    'star to it mean': float(to_surface.mean()), 'star to it p95': float(np.percentile(to_surface, 95))})
    return out


def frames(scene):
    """(name, positions, star mesh placed on it or None) of the frames compared, the simulation (at the star's
    time) and the default's median ms per step."""
    import trimesh

    from solver.bodies import sphere
    from solver.frame import KeyframeStarted
    from solver.rotation import rotation_matrix
    from solver.simulation import Simulation
    sim = Simulation(scene)
    sim.warm_up()
    rest = sim.frame().positions.astype(np.float64)
    times, star = [], None
    while sim.state.time < scene.keyframes[0].target_time(scene.time.dt) - 1e-9:
        began = time.perf_counter()
        frame = sim.step()
        times.append(time.perf_counter() - began)
        for event in (e for e in frame.events if isinstance(e, KeyframeStarted)):
            vertices, faces = event.outline  # about its particles' centroid, turned by its orientation
            placed = np.asarray(vertices) @ rotation_matrix(event.orientation).T + event.targets.mean(axis=0)
            star = trimesh.Trimesh(placed, faces, process=False)
    d = scene.spacing
    torn = np.concatenate([sphere([0, 0, 0], 0.06, d), sphere([0.2, 0, 0], 0.045, d)])
    return ([('at rest', rest, None), ('star reached', frame.positions.astype(np.float64), star),
             ('torn', torn, None)], sim, 1e3 * float(np.median(times)))


def main(argv=None):
    from solver.due import Due
    from solver.scene import load_scene
    from solver.schema import check_section
    from solver.surface.reconstruct import Reconstructor
    from solver.surface.settings import SURFACE
    from solver.surface.views import Views
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--rounds', type=int, default=5)
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/surface.csv'))
    args = p.parse_args(argv)
    scene = load_scene(SCENE)
    d = scene.spacing
    cases, sim, step_ms = frames(scene)
    rows = []
    for name, x, star in cases:
        methods = [(f'splashsurf {c}', lambda x, c=c: _splash(x, c, d, scene.density, check_section, SURFACE,
                                                               Reconstructor)) for c in (0.5, 0.75, 1.0)]
        methods += [(f'marching cubes {c}', lambda x, c=c: splatted_marching_cubes(x, d, c * d)) for c in (0.5, 0.75)]
        for method, reconstruct in methods:
            reconstruct(x)  # warm
            spent = []
            for _ in range(args.rounds):
                began = time.perf_counter()
                vertices, faces = reconstruct(x)
                spent.append(time.perf_counter() - began)
            row = {'frame': name, 'method': method, 'particles': len(x), 'ms': 1e3 * float(np.median(spent))}
            if method.startswith('marching'):  # of which scikit-image's marching cubes alone
                cell = float(method.split()[-1]) * d
                lo, shape, reach = splat_grid(x, d, cell)
                grid = np.zeros(shape)
                splat(x, lo, cell, d, reach, grid)
                began = time.perf_counter()
                marched(grid, lo, cell, 0.5 * grid.max())
                row['marching cubes alone ms'] = 1e3 * (time.perf_counter() - began)
            rows.append({**row, **quality(vertices, faces, len(x), d, star)})
    views = Views(scene, sim.model, camera_file=CAMERA)
    star_frame = cases[1][1]
    surface = views.reconstruct(star_frame, np.zeros_like(star_frame))
    views.camera.image(surface)
    spent = []
    for _ in range(args.rounds):
        began = time.perf_counter()
        image = views.camera.image(surface)
        spent.append(time.perf_counter() - began)
    camera_ms = 1e3 * float(np.median(spent))
    surface_ms = next(r['ms'] for r in rows if r['frame'] == 'star reached' and r['method'] == 'splashsurf 0.75')
    steps, made, looks = round(6.0 / scene.time.dt), 0, 0  # over 6 simulated s, as the node's Views count them
    surface_due, camera_due = Due(MAKE_RUN_SURFACE_RATE), Due(views.camera_due.rate)
    for k in range(1, steps + 1):
        publish, look = surface_due(k * scene.time.dt), camera_due(k * scene.time.dt)
        made, looks = made + (publish or look), looks + look  # one surface serves both on a step
    per_step = (made * surface_ms + looks * camera_ms) / steps
    k = image.intrinsics
    rows.append({'frame': 'star reached', 'method': f'depth camera {k.width}x{k.height}', 'particles': len(star_frame),
                 'ms': camera_ms, 'faces': len(surface.faces), 'hit pixels': int(np.isfinite(image.depth).sum())})
    rows.append({'frame': 'node', 'method': f'surface {MAKE_RUN_SURFACE_RATE:g}/s + camera {views.camera_due.rate:g}/s',
                 'particles': len(star_frame), 'ms': per_step, 'step ms': step_ms,
                 'share of node time %': 100.0 * per_step / (step_ms + per_step)})
    print(f'{os.cpu_count()} cores, NUMBA_NUM_THREADS={os.environ.get("NUMBA_NUM_THREADS", "all")}')
    table.write_csv(rows, args.csv, echo=False)
    for r in rows:
        print('  '.join(f'{k}={v:.3g}' if isinstance(v, float) else f'{k}={v}' for k, v in r.items()))
    print(f'csv: {args.csv}')


def _splash(x, cell, spacing, density, check_section, section, reconstructor):
    surface = reconstructor(check_section({'cell': cell, 'max_faces': 0}, section, '<bench>', 'surface'), spacing,
                            density)(x, np.zeros_like(x))
    return surface.vertices, surface.faces


if __name__ == '__main__':
    main()
