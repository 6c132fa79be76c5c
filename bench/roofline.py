"""The step's cost in passes over its pairs: each kernel of the default step, and the whole step, in units
of the cheapest pass over the same neighbour pairs, measured in the same process and on the same state.

The unit is written here, not taken from the solver: a float32 sum of the cubic kernel over the SPH
neighbour table (each pair read once, one float per particle written), on the solver's own threads. A lean
substep of this method is 10-15 such passes (docs/performance.md); a kernel at many passes is where the
step's time goes. Each size runs quiet and then beside one busy process (`yes > /dev/null`), after
--untimed steps (the fall over: the hold's substeps). The kernels' rows are bench/profile_step.py's (each
effect's own profile(), each called alone on the same state, so an iteration that converges at once on a
repeat, such as the clusters' rotations, is cheaper there than in a step); `sum of kernels` is what they add
up to; the `in the step` rows are the step's own timing by part (Simulation.seconds) over the same whole
checked steps as `step`, their median; the gap between the sum and the step is what lies between kernels
(Python, launches, copies) and what the isolated calls miss.

    .venv/bin/python bench/roofline.py [--particles 10000 100000] [--untimed 60] [--repeats 15] [--quiet-only]

Prints a table (passes per output step) and writes bench/results/roofline.csv."""
import argparse
import os

import numpy as np
from numba import njit, prange

import table
from bench_step import ROOT, median_ms, resized
from busy import busy_processes
from profile_step import kernels


@njit(cache=True, parallel=True)
def unit_pass(x, table, counts, inv_h, out):
    """sum_j W(|x_i - x_j|) in float32 over the table: the pass every other is counted in."""
    for i in prange(x.shape[0]):
        acc = np.float32(0.0)
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        for jj in range(counts[i]):
            j = table[i, jj]
            d0 = xi0 - x[j, 0]
            d1 = xi1 - x[j, 1]
            d2 = xi2 - x[j, 2]
            q = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2) * inv_h
            t = max(np.float32(0.0), np.float32(1.0) - q)
            u = max(np.float32(0.0), np.float32(0.5) - q)
            acc += np.float32(2.0) * t * t * t - np.float32(8.0) * u * u * u
        out[i] = acc


def unit_ms(sim, repeats):
    """The unit pass's median ms, and the table's pairs, on the grid built from the current state."""
    grid = sim.substep.grid
    grid.build(sim.state.x)
    x = sim.state.x.astype(np.float32)
    out = np.empty(len(x), dtype=np.float32)
    call = lambda: unit_pass(x, grid.table, grid.counts, np.float32(1.0 / grid.radius), out)  # noqa: E731
    call()
    return median_ms(call, repeats), int(grid.counts.sum())


def measure(sim, repeats, load):
    """Rows of passes per output step for each kernel, their sum, and the whole step, on `sim` as it stands."""
    substeps = np.mean([sim.step().substeps for _ in range(5)])
    unit, pairs = unit_ms(sim, repeats)
    rows = []
    for name, per_step, call in kernels(sim, substeps):
        call()
        ms = median_ms(call, repeats)
        rows.append((name, per_step, ms))
    total = sum(per_step * ms for _, per_step, ms in rows)
    steps, parts = [], []
    for _ in range(repeats):
        before = dict(sim.seconds)
        steps.append(median_ms(sim.step, 1))
        parts.append({k: 1e3 * (sim.seconds[k] - before[k]) for k in before})
    unit = min(unit, unit_ms(sim, repeats)[0])  # the unit again, after: the better of the two
    rows += [('sum of kernels', 1.0, total)]
    rows += [(f'in the step: {k}', 1.0, float(np.median([p[k] for p in parts]))) for k in parts[0]]
    rows += [('step', 1.0, float(np.median(steps)))]
    n = sim.model.count
    return [{'particles': n, 'load': load, 'kernel': name, 'calls_per_step': per_step, 'ms_per_call': ms,
             'ms_per_step': per_step * ms, 'passes': per_step * ms / unit, 'unit_ms': unit,
             'ns_per_pair_visit': 1e6 * unit / pairs, 'substeps': substeps} for name, per_step, ms in rows]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--particles', type=int, nargs='+', default=[10000, 100000])
    p.add_argument('--untimed', type=int, default=60)
    p.add_argument('--repeats', type=int, default=15)
    p.add_argument('--quiet-only', action='store_true', help='no run beside a busy process')
    p.add_argument('--csv', default=os.path.join(ROOT, 'bench/results/roofline.csv'))
    args = p.parse_args(argv)
    rows = []
    for n in args.particles:
        sim = resized(None, n)
        sim.warm_up()
        for _ in range(args.untimed):
            sim.step()
        rows += measure(sim, args.repeats, 'quiet')
        if not args.quiet_only:
            with busy_processes(1, ('yes',)):
                rows += measure(sim, args.repeats, 'busy')
    runs = list(dict.fromkeys((r['particles'], r['load']) for r in rows))
    names = list(dict.fromkeys(r['kernel'] for r in rows))
    cell = {(r['particles'], r['load'], r['kernel']): r for r in rows}
    print('passes per output step (unit: a float32 kernel sum over the SPH neighbour table)')
    print(f"{'kernel':36s}" + ''.join(f'{f"{n} {load}":>13s}' for n, load in runs))
    for name in names:
        print(f'{name:36s}' + ''.join(f"{cell[(n, load, name)]['passes']:13.1f}" if (n, load, name) in cell
                                      else f"{'':13s}" for n, load in runs))
    for key, label in (('unit_ms', 'unit pass, ms'), ('ns_per_pair_visit', 'ns a pair visit'),
                       ('substeps', 'substeps a step')):
        print(f'{label:36s}' + ''.join(f"{cell[(n, load, 'step')][key]:13.2f}" for n, load in runs))
    print(f"{'step, ms':36s}" + ''.join(f"{cell[(n, load, 'step')]['ms_per_step']:13.1f}" for n, load in runs))
    table.write_csv(rows, args.csv)
    return rows


if __name__ == '__main__':
    main()
