"""Milliseconds per step, by part, for the default scene at several particle counts.

    .venv/bin/python bench/bench_step.py [--sizes 1000 10000 50000 100000] [--steps 60]
        [--integrators explicit sweeps] [--csv bench/results/step.csv]

The scene's ball (default: the keyframed slime, config/scenes/default_explicit.yaml
for explicit and default.yaml for sweeps) is resized to each count (same spacing and parameters; the ball
keeps its clearance above the floor and the keyframe is scaled to its volume, resting on the floor as before),
under each integrator (explicit as the scene has it; sweeps with substeps of at most 1/120 s). Each size and integrator runs in its own process after the JIT warm-up, takes
a few untimed steps, then times --steps steps; the table gives the median of
each part of a step, the simulated seconds per wall second (dt / median
step), the cost per 1,000 particles (flat when the step scales linearly), the warm-up time and
the memory held in arrays per particle. A
benchmark, not a test: these machines are shared, so compare figures from
one run only."""
import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import table

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)


def array_bytes(*objects):
    """Bytes in the numpy arrays held (one level deep) by these objects."""
    seen, total = set(), 0
    for obj in objects:
        for value in vars(obj).values():
            if isinstance(value, np.ndarray) and id(value) not in seen:
                seen.add(id(value))
                total += value.nbytes
    return total


SWEEP_SUBSTEP = 0.0083334  # s: sweeps runs take substeps of at most this: two in a scene's 1/60 s (0.0166667)
SCENES = {'explicit': os.path.join(ROOT, 'config/scenes/default_explicit.yaml'),  # the reference
          'sweeps': os.path.join(ROOT, 'config/scenes/default.yaml')}  # the default: the same slime, large steps


def under(scene, integrator, longest=SWEEP_SUBSTEP):
    """The scene stepped by `integrator`: explicit with the scene's own time settings (it needs time.adaptive to
    hold SPH's sound limit); sweeps with fixed substeps of at most `longest` (no time.adaptive) and the scene's
    time.sweeps."""
    import math

    from solver.schema import Params
    if integrator == 'explicit':
        if scene.time.integrator != 'explicit' and scene.time.adaptive is None:
            raise ValueError(f'scene {scene.name!r} has no time.adaptive for the explicit integrator to choose its '
                             f"substeps with: give the explicit reference's own scene ({SCENES['explicit']})")
        return replace(scene, time=Params(scene.time, integrator='explicit'))
    n = max(1, math.ceil(scene.time.dt / longest - 1e-6))
    return replace(scene, time=Params(scene.time, integrator='sweeps', substeps=n, adaptive=None))


def resized(scene_path, particles, integrator=None):
    """A Simulation of the scene (None: the default scene of `integrator`, SCENES) with its (first) ball resized
    to about `particles` particles (and stepped by `integrator`, if given)."""
    from solver.bodies import sample
    from solver.scene import load_scene
    from solver.simulation import Simulation
    scene = load_scene(scene_path or SCENES[integrator or 'sweeps'])
    if integrator is not None:
        scene = under(scene, integrator)
    body = scene.bodies[0]
    n0 = len(sample(body, scene.spacing, scene.base_dir))
    ratio = (particles / n0) ** (1 / 3)
    x, y, z = body.center
    ball = type(body)(body, radius=body.radius * ratio, center=(x, y, z + body.radius * (ratio - 1.0)))
    keyframes = [replace(kf, fit_volume=True,
                         position=None if kf.position is None else (*kf.position[:2], kf.position[2] * ratio))
                 for kf in scene.keyframes]
    return Simulation(replace(scene, bodies=[ball], keyframes=keyframes))


def measure(scene_path, particles, steps, untimed, integrator=None):
    sim = resized(scene_path, particles, integrator)
    warm = sim.warm_up()
    for _ in range(untimed):
        sim.step_unchecked()
    samples, substeps = [], []
    for _ in range(steps):
        before = dict(sim.seconds)
        sim.step_unchecked()
        samples.append({k: sim.seconds[k] - before[k] for k in before})
        substeps.append(sim.substep.count)
    parts = {k: 1e3 * float(np.median([s[k] for s in samples])) for k in samples[0]}
    total = 1e3 * float(np.median([sum(s.values()) for s in samples]))
    holders = [sim, sim.model, sim.state, *sim.effects.values()] + [g for g in (sim.substep.grid,) if g is not None]
    holders += [e.clusters for e in sim.effects.values() if hasattr(e, 'clusters')]
    return {'particles': sim.model.count, 'integrator': sim.scene.time.integrator,
            'mean_substeps': float(np.mean(substeps)), 'step_ms': total,
            'ms_per_1k_particles': total / (sim.model.count / 1e3), **{f'{k}_ms': v for k, v in parts.items()},
            'frame_ms': median_ms(sim.frame), 'health_check_ms': median_ms(lambda: sim.guard.check(sim.state, 1)),
            'step_save_ms': median_ms(sim.state.save),
            **pair_rates(sim), 'sim_s_per_wall_s': sim.dt / (total / 1e3),
            'warm_up_s': warm, 'bytes_per_particle': array_bytes(*holders) / sim.model.count}


def median_ms(call, repeats=10):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        call()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def pair_rates(sim):
    """Neighbour pairs per particle, and millions of pairs per second in each pass of the effects that read
    the shared neighbour grid (sph: its density and force passes)."""
    grid = sim.substep.grid
    if grid is None:
        return {}
    grid.build(sim.state.x)
    pairs = float(grid.counts.sum())
    dv = np.zeros_like(sim.state.x)
    rates = {'pairs_per_particle': pairs / sim.model.count}
    for name, effect in sim.effects.items():
        if effect.needs_neighbors:
            for label, _, _, call in effect.profile(sim.state, sim.substep, dv):
                rates[f"{name}_{label or 'pass'}_mpairs_per_s"] = pairs / median_ms(call) / 1e3
    return rates


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', help="a scene file (default: each integrator's default scene, SCENES)")
    p.add_argument('--sizes', type=int, nargs='+', default=[1000, 10000, 50000, 100000])
    p.add_argument('--steps', type=int, default=60)
    p.add_argument('--untimed', type=int, default=10)
    p.add_argument('--integrators', nargs='+', choices=('explicit', 'sweeps'), default=['explicit', 'sweeps'],
                   help='each size under each (sweeps: substeps of at most 1/120 s)')
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/step.csv'))
    p.add_argument('--one', type=int, help=argparse.SUPPRESS)  # child process: measure one size
    args = p.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.scene, args.one, args.steps, args.untimed, args.integrators[0])))
        return
    rows = []
    for n in args.sizes:
        for integrator in args.integrators:
            scene = ['--scene', args.scene] if args.scene else []
            out = subprocess.run([sys.executable, __file__, *scene, '--one', str(n), '--steps',
                                  str(args.steps), '--untimed', str(args.untimed), '--integrators', integrator],
                                 capture_output=True, text=True, check=True)
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    table.write(rows, args.csv)
    return rows


if __name__ == '__main__':
    main()
