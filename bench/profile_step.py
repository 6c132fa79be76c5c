"""Where a step's time goes, kernel by kernel: the profile to read before optimising.

    .venv/bin/python bench/profile_step.py [--scene SCENE] [--particles 10000]
        [--untimed 30] [--repeats 15] [--integrator explicit|sweeps] [--csv bench/results/profile.csv]

Runs the scene (its ball resized to --particles) for --untimed steps, then
calls each kernel of a step on that state --repeats times and reports the
median in ms, with how often an output step calls it (the substeps the
untimed steps took on average; cluster rebuilds once per refresh_time), so
`ms_per_step` adds up to an output step. The neighbour
rows split the grid build into its two halves (sort into cells, query). A
benchmark, not a test."""
import argparse
import os

import numpy as np
import table
from bench_step import ROOT, median_ms, resized


def kernels(sim, substeps=1.0):
    """(name, calls per output step, zero-argument callable) for each kernel the scene's step runs, from each
    effect's own profile() in the order the step calls them; `substeps`: how many a step takes on average."""
    from solver.simulation import _integrate, _max_norm2
    state, sub = sim.state, sim.substep
    dv = np.zeros_like(state.x)
    rows = []
    if sub.grid is not None:
        rows += grid_stages('neighbors', sub.grid, state.x, substeps)

    def effect_rows(effects):
        return [(f'{name} {label}'.rstrip(), calls * (substeps if per == 'substep' else 1.0), call)
                for name, effect in effects for label, calls, per, call in effect.profile(state, sub, dv)]
    rows += effect_rows(sim.velocity_effects)
    if sim.control is not None:
        from solver.keyframes.bounds import max_distance
        rows.append(('keyframe on-time check', 1, lambda: max_distance(state.x, sim.control.targets)))
        rows.append(('keyframe control', substeps, lambda: sim.control.adjust_velocity(sub, dv.copy())))
    xc, vc = state.x.copy(), state.v.copy()
    rows.append(('integrate', substeps, lambda: _integrate(xc, vc, dv, sub.h, np.inf)))
    rows += effect_rows(sim.collision_effects)
    if sim.sweeps is not None:  # the walls' speculative contact, before each sweep and after the last
        trial = state.v.astype(np.float64)
        rows.append(('walls: speculative contact', (sim.sweeps + 1) * substeps, lambda: sim._limit_velocity(trial)))
    # the largest speed before the substeps; each velocity effect's dv (and, adaptive, the whole dv) checked
    checks = len(sim.velocity_effects) + (sim.scene.time.adaptive is not None)
    rows.append(('speed and finite checks', 1 + checks * substeps, lambda: _max_norm2(dv)))
    rows.append(('health check', 1, lambda: sim.guard.check(state, 1)))
    rows.append(('frame', 1, sim.frame))
    return rows


def grid_stages(label, grid, x, per_step=1.0):
    """A grid build in its two halves: sorting into cells, and the query."""
    return [(f'{label}: sort', per_step, lambda: grid.sort(x)), (f'{label}: query', per_step, grid.query)]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--scene', help="a scene file (default: the integrator's default scene, bench_step.SCENES)")
    p.add_argument('--particles', type=int, default=10000)
    p.add_argument('--untimed', type=int, default=30)
    p.add_argument('--repeats', type=int, default=15)
    p.add_argument('--integrator', choices=('explicit', 'sweeps'),
                   help="step by this one (sweeps: substeps of at most 1/120 s; default: the scene's)")
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/profile.csv'))
    args = p.parse_args(argv)
    sim = resized(args.scene, args.particles, args.integrator)
    sim.warm_up()
    substeps = np.mean([sim.step().substeps for _ in range(args.untimed)])
    rows = []
    for name, per_step, call in kernels(sim, substeps):
        call()  # compile outside the timing
        ms = median_ms(call, args.repeats)
        rows.append({'kernel': name, 'calls_per_step': per_step, 'ms_per_call': ms, 'ms_per_step': ms * per_step})
    total = sum(r['ms_per_step'] for r in rows)
    rows.append({'kernel': 'total', 'calls_per_step': 1.0, 'ms_per_call': total, 'ms_per_step': total})
    os.makedirs(os.path.dirname(args.csv), exist_ok=True)
    print(f'{sim.model.count} particles, {args.scene or sim.scene.name}, integrator {sim.scene.time.integrator}, after {args.untimed} '
          f'steps ({substeps:.1f} substeps each)')
    print(f"{'kernel':28s}{'calls/step':>12s}{'ms/call':>10s}{'ms/step':>10s}{'share':>8s}")
    for r in rows:
        print(f"{r['kernel']:28s}{r['calls_per_step']:12.2f}{r['ms_per_call']:10.3f}{r['ms_per_step']:10.3f}"
              f"{100 * r['ms_per_step'] / total:7.1f}%")
    table.write_csv(rows, args.csv)
    return rows


if __name__ == '__main__':
    main()
