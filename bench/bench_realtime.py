"""Real time: simulated seconds per wall second end to end, the longest gap between clouds, the particle budget.

    .venv/bin/python bench/bench_realtime.py [--steps 42] [--sizes 1000 2500 5000 10000 20000 50000]
        [--seconds 0.5] [--integrators explicit sweeps] [--out docs/realtime]

(a) The default scene through sim_node as `make run` starts it (as fast as
    possible, publishing, MCAP and rerun recording) and through slime-sim's
    loop (the solver alone, nothing recorded), under each integrator
    (sweeps: the default scene, two substeps of 1/120 s; explicit: its
    reference, config/scenes/default_explicit.yaml), one after the other: simulated seconds per wall
    second, the share of the node's busy time spent publishing and
    recording (its summary), and the longest wall-time gap between two
    clouds (received by a subscriber in this process) or, for slime-sim,
    between two frames, in ms and in median gaps (as fast as possible, a
    step's wall time is the output step).
(b) The same beside one busy process (`yes > /dev/null`, started here).
(c) The real-time particle budget: the default scene's ball (keyframe
    included) resized to each of --sizes, --seconds of simulated time in
    slime-sim's loop on 2 threads after its first step (which pairs the
    keyframe in the step; the node pairs later ones in its worker):
    simulated seconds per wall second, and the largest count that keeps 1.0 (log-log
    interpolation between the sizes measured).

Writes OUT/e2e.csv, OUT/budget.csv and OUT/budget.png and prints both
tables. A benchmark, not a test: compare figures from one run only."""
import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'bench'))
import table  # noqa: E402

DEFAULT = os.path.join(ROOT, 'config/scenes/default.yaml')


def scene_file(integrator, directory):
    """The default scene of `integrator` (bench_step.SCENES: the explicit reference or the default) as a file in
    `directory` with its mesh paths made absolute, for the node and slime-sim, which read scene files."""
    import yaml

    from bench_step import SCENES
    source = SCENES[integrator]
    with open(source, encoding='utf-8') as f:
        data = yaml.safe_load(f)
    for kf in data.get('keyframes', []):
        kf['mesh'] = os.path.normpath(os.path.join(os.path.dirname(source), kf['mesh']))
    path = os.path.join(directory, f'default_{integrator}.yaml')
    with open(path, 'w', encoding='utf-8') as f:
        yaml.safe_dump(data, f)
    return path


def through_node(steps, ros, scene=DEFAULT):
    """sim_node on a scene (the default) as make run starts it; a subscriber here times the clouds."""
    from sensor_msgs.msg import PointCloud2
    arrivals = []
    sub = ros.create_subscription(PointCloud2, 'points', lambda _: arrivals.append(time.perf_counter()), 10,
                                  raw=True)
    with tempfile.TemporaryDirectory() as out:
        summary_path = os.path.join(out, 'summary.json')
        proc = subprocess.Popen(
            [sys.executable, '-m', 'slime_ros.ros.sim_node', '--ros-args', '-p', f'scene:={scene}',
             '-p', f'max_steps:={steps}', '-p', 'real_time_factor:=0.0', '-p', f'summary_path:={summary_path}',
             '-p', f'record_mcap:={out}/run.mcap', '-p', f'record_rrd:={out}/run.rrd'],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        import rclpy
        while proc.poll() is None:
            rclpy.spin_once(ros, timeout_sec=0.01)
        for _ in range(50):  # what is still in flight
            rclpy.spin_once(ros, timeout_sec=0.01)
        if proc.returncode != 0:
            raise RuntimeError(f'sim_node failed: {proc.stderr.read()}')
        summary = json.load(open(summary_path))
    ros.destroy_subscription(sub)
    busy = summary['step_seconds'] + summary['output_seconds']
    return {'run': 'sim_node (publishing, MCAP, rerun)', 'steps': summary['steps'],
            'simulated_s_per_wall_s': summary['simulated_seconds_per_wall_second'],
            'output_share': summary['output_seconds'] / busy,
            **gaps(arrivals), 'clouds_received': len(arrivals),
            'output_step_ms': 1e3 * summary['simulated_seconds'] / summary['steps']}


def through_solver(scene_path, steps, particles=None, tune_threads=True):
    """slime-sim's loop, timing each frame; `particles` resizes the ball."""
    from bench_step import resized
    from slime_ros.offline.runner import run
    from solver.simulation import Simulation
    sim = resized(scene_path, particles) if particles else Simulation.from_file(scene_path)
    arrivals = []
    summary, _, _ = run(sim, steps, save_every=steps, progress=False, tune_threads=tune_threads,
                        on_frame=lambda frame: arrivals.append(time.perf_counter()))
    return sim, summary, arrivals


def gaps(arrivals):
    """The longest wall-time gap between two clouds, ms, and the same in median gaps."""
    between = sorted(b - a for a, b in zip(arrivals, arrivals[1:]))
    if not between:
        return {'longest_gap_ms': math.nan, 'longest_gap_in_median_gaps': math.nan}
    median = between[len(between) // 2]
    return {'longest_gap_ms': 1e3 * between[-1], 'longest_gap_in_median_gaps': between[-1] / median}


def end_to_end(steps, ros, load, scenes):
    """Each integrator's scene through the node and through slime-sim's loop, alternating."""
    rows = []
    for integrator, scene in scenes.items():
        rows.append({'integrator': integrator, **through_node(steps, ros, scene)})
        _, summary, arrivals = through_solver(scene, steps)
        rows.append({'integrator': integrator, 'run': 'slime-sim loop (solver only)', 'steps': summary['steps'],
                     'simulated_s_per_wall_s': summary['simulated_seconds_per_wall_second'], 'output_share': 0.0,
                     **gaps(arrivals), 'clouds_received': len(arrivals),
                     'output_step_ms': 1e3 * summary['dt']})
    return [{'load': load, **r} for r in rows]


def budget(sizes, seconds, scenes):
    from solver.scene import load_scene
    steps = max(2, round(seconds / load_scene(DEFAULT).time.dt))
    rows = []
    for n in sizes:
        for integrator, scene in scenes.items():
            sim, summary, arrivals = through_solver(scene, steps + 1, n, tune_threads=False)  # 2 threads, quiet
            wall = arrivals[-1] - arrivals[0]  # from the first frame: its step pairs the keyframe in the step
            rows.append({'integrator': integrator, 'particles': sim.model.count,
                         'simulated_s_per_wall_s': steps * sim.dt / wall, 'ms_per_output_step': 1e3 * wall / steps,
                         'mean_substeps': summary['substeps']['mean']})
            print(f"  {integrator:8s} {sim.model.count:7d} particles: "
                  f"{rows[-1]['simulated_s_per_wall_s']:.3f} simulated s per wall s", flush=True)
    return rows


def largest_real_time(rows):
    """The particle count at 1.0 simulated s per wall s, interpolated in log-log; None if no size reaches it."""
    pts = sorted((r['particles'], r['simulated_s_per_wall_s']) for r in rows)
    for (n0, r0), (n1, r1) in zip(pts, pts[1:]):
        if r0 >= 1.0 > r1:
            f = math.log(r0) / (math.log(r0) - math.log(r1))
            return round(math.exp(math.log(n0) + f * (math.log(n1) - math.log(n0))))
    return pts[-1][0] if pts and pts[-1][1] >= 1.0 else None


def plot(rows, at_one, path):
    """Simulated s per wall s against the particle count, one curve per integrator (at_one: integrator -> the
    count at 1.0, or None)."""
    plt = table.pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    for integrator, count in at_one.items():
        sel = [r for r in rows if r['integrator'] == integrator]
        ax.loglog([r['particles'] for r in sel], [r['simulated_s_per_wall_s'] for r in sel], 'o-',
                  label=f'{integrator}: {count or "no size"} at 1.0')
        if count:
            ax.axvline(count, color='grey', lw=0.8, ls='--')
    ax.axhline(1.0, color='grey', lw=0.8)
    ax.legend()
    ax.set_xlabel('particles (the default material, keyframe included)')
    ax.set_ylabel('simulated s per wall s')
    ax.set_title('real-time budget on 2 cores')
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--steps', type=int, default=42)
    p.add_argument('--sizes', type=int, nargs='+', default=[1000, 2500, 5000, 10000, 20000, 50000])
    p.add_argument('--seconds', type=float, default=0.5)
    p.add_argument('--integrators', nargs='+', choices=('explicit', 'sweeps'), default=['explicit', 'sweeps'],
                   help='each run under each (bench_step.SCENES: the default and its explicit reference)')
    p.add_argument('--out', default=os.path.join(ROOT, 'docs/realtime'))
    args = p.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.randrange(1, 101)))  # this run's own graph
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import rclpy
    rclpy.init()
    ros = rclpy.create_node('bench_realtime')
    with tempfile.TemporaryDirectory() as scenes_dir:
        scenes = {name: scene_file(name, scenes_dir) for name in args.integrators}
        rows = end_to_end(args.steps, ros, 'quiet', scenes)
        busy = subprocess.Popen(['yes'], stdout=subprocess.DEVNULL)
        try:
            rows += end_to_end(args.steps, ros, 'beside yes', scenes)
        finally:
            busy.kill()
            busy.wait()
        ros.destroy_node()
        rclpy.shutdown()
        print(f"{'load':12s}{'integrator':11s}{'run':38s}{'sim s/wall s':>14s}{'output':>8s}{'longest gap':>13s}"
              f"{'in medians':>12s}")
        for r in rows:
            print(f"{r['load']:12s}{r['integrator']:11s}{r['run']:38s}{r['simulated_s_per_wall_s']:14.3f}"
                  f"{100 * r['output_share']:7.1f}%{r['longest_gap_ms']:10.1f} ms{r['longest_gap_in_median_gaps']:12.2f}")
        table.write_csv(rows, os.path.join(args.out, 'e2e.csv'))
        print('real-time budget (quiet):')
        sizes = budget(args.sizes, args.seconds, scenes)
    at_one = {name: largest_real_time([r for r in sizes if r['integrator'] == name]) for name in args.integrators}
    print('largest count at 1.0 simulated s per wall s: '
          + ', '.join(f'{name} {count}' for name, count in at_one.items()))
    table.write_csv(sizes, os.path.join(args.out, 'budget.csv'))
    plot(sizes, at_one, os.path.join(args.out, 'budget.png'))
    return rows, sizes, at_one


if __name__ == '__main__':
    main()
