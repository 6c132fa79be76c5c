"""What a collider costs a step: the default scene (about 10k particles) alone, with a moving sphere, and with a
moving mesh collider of about 5k faces, stepped in turns in one process, each twice: as the scene has it (its
substeps chosen by time.adaptive, so a slime the collider pushes faster takes more of them) and at a fixed two
substeps a step (the same physics work: what the collider itself costs); the runs are named run/adapt and
run/fix2.

    .venv/bin/python bench/bench_colliders.py [--steps 42] [--rounds 5] [--integrator sweeps|explicit]
        [--csv bench/results/colliders.csv]

Each collider crosses the ball on the floor at 0.5 m/s (the same path for both), so it is in contact for most of
the run. The three simulations take --steps steps in turns, --rounds times after a warm-up, so that the
machine's drift falls on all alike; the table gives the median ms per step of each, its ratio to the scene
alone, the mean substeps, the colliders' own share of the step (their contact passes and the walls' extra
settling passes, from the step's timing table), the mesh's build time and its distance grid. A benchmark, not a
test: compare figures from one run."""
import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np
import table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

PATH = [{'time': 0.0, 'position': [-0.3, 0.0, 0.06]}, {'time': 1.2, 'position': [0.3, 0.0, 0.06]}]


def with_collider(scene, shape):
    """The scene with one collider (None: as it is)."""
    from solver.effects import colliders
    from solver.schema import check_section
    if shape is None:
        return scene
    block = check_section({'shapes': [{'name': 'tool', 'path': PATH, **shape}]}, colliders.PARAMS, '<bench>',
                          'effects.colliders')
    return replace(scene, effects={**scene.effects, 'colliders': block})


def fixed(scene):
    """The scene at two substeps a step whatever happens (no time.adaptive)."""
    from solver.schema import Params
    return replace(scene, time=Params(scene.time, substeps=2, adaptive=None))


def main(argv=None):
    import trimesh

    from bench_step import SCENES
    from solver.scene import load_scene
    from solver.simulation import Simulation
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--steps', type=int, default=42)
    p.add_argument('--rounds', type=int, default=5)
    p.add_argument('--integrator', choices=tuple(SCENES), default='sweeps')
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/colliders.csv'))
    args = p.parse_args(argv)
    scene = load_scene(SCENES[args.integrator])
    with tempfile.TemporaryDirectory() as tmp:
        mesh = os.path.join(tmp, 'ball.stl')
        ball = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
        ball.export(mesh)
        variants = {'alone': None, 'sphere': {'shape': 'sphere', 'radius': 0.05},
                    'mesh': {'shape': 'mesh', 'mesh': mesh}}
        sims, build, alone = {}, {}, {}
        for mode, timing in (('adapt', lambda sc: sc), ('fix2', fixed)):
            for name, shape in variants.items():
                began = time.perf_counter()
                sims[mode, name] = Simulation(timing(with_collider(scene, shape)))
                build[mode, name] = time.perf_counter() - began
        for sim in sims.values():
            sim.warm_up()
            sim.step()
        times = {key: [] for key in sims}
        substeps = {key: [] for key in sims}
        own = dict.fromkeys(sims, 0.0)
        for _ in range(args.rounds):
            for key, sim in sims.items():
                if sim.state.step >= scene.time.steps:
                    sims[key] = sim = Simulation(sim.scene)
                before = {k: sim.seconds.get(k, 0.0) for k in ('colliders', 'boundary')}
                for _ in range(args.steps):
                    began = time.perf_counter()
                    substeps[key].append(sim.step().substeps)
                    times[key].append(time.perf_counter() - began)
                own[key] += sum(sim.seconds.get(k, 0.0) - v for k, v in before.items())
    rows = []
    for (mode, name), sim in sims.items():
        median = float(np.median(times[mode, name]))
        alone[mode] = alone.get(mode, median)
        walls = own[mode, 'alone'] / len(times[mode, 'alone'])  # the walls' own time, without colliders
        tool = sim.colliders.items[0] if sim.colliders is not None else None
        rows.append({'run': f'{name}/{mode}', 'particles': sim.model.count, 'ms per step': 1e3 * median,
                     'ratio to alone': median / alone[mode], 'substeps': float(np.mean(substeps[mode, name])),
                     'colliders %': 100.0 * (own[mode, name] / len(times[mode, name]) - walls) / alone[mode],
                     'steps timed': len(times[mode, name]), 'build s': build[mode, name],
                     'faces': len(ball.faces) if name == 'mesh' else '',
                     'grid nodes': tool.grid.size if tool is not None and name == 'mesh' else ''})
    print(f'{args.integrator}, {os.cpu_count()} cores, NUMBA_NUM_THREADS={os.environ.get("NUMBA_NUM_THREADS", "all")}')
    table.write(rows, args.csv)


if __name__ == '__main__':
    main()
