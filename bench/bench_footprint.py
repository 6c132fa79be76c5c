"""The estimate against what a run takes: slime-sim on the default scene at spacings of about 10k, 100k and
1M particles, each in its own process, its peak RSS (the kernel's, from wait4) against the estimate it printed
(solver.footprint, in its summary). Also what footprint's constants are measured from: the compiled kernels'
memory (a tiny run, kernels cached and, with --cold, compiled into an empty cache) and the step's cost per
particle and substep by part (the 100k run's timing table). Quiet machine: the step costs are times.

    .venv/bin/python bench/bench_footprint.py [--counts 10000 100000 1000000] [--steps 3] [--cold]
                                             [--csv bench/results/footprint.csv]

Prints the table and writes the CSV; exits 1 if an estimate is off the peak by more than 20%."""
import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [HERE, ROOT]

import table  # noqa: E402
import yaml  # noqa: E402

SCENES = os.path.join(ROOT, 'config', 'scenes')
MB = 2 ** 20


def scene_at(count, folder, name='default'):
    """A shipped scene (a ball of 10,059 particles) at the spacing that holds about `count` particles (meshes
    made absolute)."""
    with open(os.path.join(SCENES, f'{name}.yaml')) as f:
        data = yaml.safe_load(f)
    data['spacing'] = round(data['spacing'] * (10059 / count) ** (1 / 3), 6)
    for kf in data.get('keyframes', []):
        kf['mesh'] = os.path.join(SCENES, kf['mesh'])
    path = os.path.join(folder, f'{name}_{count}.yaml')
    with open(path, 'w') as f:
        yaml.safe_dump(data, f)
    return path


def run(scene, steps, folder, env=None):
    """(summary, peak RSS bytes) of one slime-sim run in its own process (the kernel's figure, from wait4)."""
    out = os.path.join(folder, 'out')
    with tempfile.TemporaryFile('w+') as err:
        proc = subprocess.Popen([os.path.join(os.path.dirname(sys.executable), 'slime-sim'), scene, '--steps',
                                 str(steps), '--no-progress', '--out', out], cwd=ROOT, stdout=subprocess.DEVNULL,
                                stderr=err, env={**os.environ, **(env or {})})
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode:
            err.seek(0)
            raise SystemExit(f'slime-sim {scene} failed:\n{err.read()}')
    with open(os.path.join(out, 'summary.json')) as f:
        return json.load(f), usage.ru_maxrss * 1024


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--counts', type=int, nargs='+', default=[10_000, 100_000, 1_000_000])
    p.add_argument('--steps', type=int, default=3)
    p.add_argument('--cold', action='store_true', help='also measure the kernels compiled into an empty cache')
    p.add_argument('--csv', default=os.path.join(HERE, 'results', 'footprint.csv'))
    args = p.parse_args(argv)
    from solver import effects, footprint
    rows, off = [], False
    with tempfile.TemporaryDirectory() as folder:
        for kind in ('loaded', 'compiling') if args.cold else ('loaded',):
            for name in ('drop', 'default'):  # without keyframes, with one (trimesh and the pairing's kernels)
                env = {'NUMBA_CACHE_DIR': os.path.join(folder, f'cache_{name}')} if kind == 'compiling' else {}
                summary, peak = run(scene_at(100, folder, name), 1, folder, env)  # compiling: each its own cache
                fixed = summary['estimate']['fixed_bytes']
                arrays = summary['estimate']['bytes'] - sum(fixed.values())
                measured = peak - fixed['process'] - arrays
                constant = sum(v for k, v in fixed.items() if k != 'process')
                print(f'kernels {kind}, {name}: peak {peak / MB:.0f} MB - process at the estimate '
                      f"{fixed['process'] / MB:.0f} MB - arrays {arrays / MB:.1f} MB = {measured / MB:.0f} MB "
                      f'(footprint: {constant / MB:.0f} MB)')
                rows.append({'run': f'{name}, 100, kernels {kind}', 'particles': summary['particles'],
                             'kernels_mb': round(measured / MB, 1), 'footprint_mb': round(constant / MB, 1)})
        costs = None
        for count in args.counts:
            summary, peak = run(scene_at(count, folder), args.steps, folder)
            estimate = summary['estimate']
            ratio = estimate['bytes'] / peak
            off = off or abs(ratio - 1.0) > 0.2
            rows.append({'run': f'default, {count:,}', 'particles': summary['particles'],
                         'estimate_mb': round(estimate['bytes'] / MB, 1), 'peak_rss_mb': round(peak / MB, 1),
                         'estimate_over_peak': round(ratio, 3), 'within_20pct': abs(ratio - 1.0) <= 0.2,
                         'estimated_ms_per_step': estimate['ms_per_step'],
                         'solver_ms_per_step': round(sum(summary['ms_per_step_by_part'].values()), 2),
                         'substeps_mean': round(summary['substeps']['mean'], 2),
                         'wall_ms_per_step': round(1e3 * summary['wall_seconds'] / summary['steps'], 2)})
            if costs is None or abs(count - 100_000) < abs(costs[0] - 100_000):
                work = summary['particles'] * summary['substeps']['mean'] * summary['steps']
                costs = (count, {part: round(ms * summary['steps'] * 1e3 / work, 4)
                                 for part, ms in summary['ms_per_step_by_part'].items()})
    declared = {**footprint.STEP_US, **{name: cls.step_us for name, cls in effects.classes(effects.REGISTRY).items()}}
    print(f'us per particle and substep at {costs[0]:,} particles (declared: footprint.STEP_US and each effect\'s '
          f'step_us: {declared}):')
    print(f'  {costs[1]}')
    rows.append({'run': f'us per particle-substep, {costs[0]:,}', **{f'us_{k}': v for k, v in costs[1].items()}})
    table.write_csv(rows, args.csv)
    for row in rows:
        print('  ' + ', '.join(f'{k} {v}' for k, v in row.items()))
    return 1 if off else 0


if __name__ == '__main__':
    sys.exit(main())
