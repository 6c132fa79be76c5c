"""slime-sim: run a scene headless, without ROS, and leave its results on disk.

    slime-sim SCENE [--steps N] [--out DIR] [--summary-json PATH] [--save-every K]
              [--mcap PATH [--mcap-compression zstd|lz4|none] [--chunk-bytes B]] [--rrd PATH]
              [--surface [npz|ply] [--surface-rate R]] [--camera FILE] [--dry-run] [--max-memory M]

Before anything is built it says what the run will take (solver.footprint:
particles, memory, ms per step) and refuses, exit 2, a run whose estimate is
over the memory available (or --max-memory), naming the figures and a
spacing that fits; --dry-run stops there. The long parts of the set-up
(sampling bodies and keyframe meshes, the JIT warm-up) show a progress bar
once they take over a second.

Writes DIR/trajectory.npz (positions every K steps, float32, particles in
step-0 order; a scene whose spawns change the particle count pads each frame
with NaN to the largest and adds `counts`) and DIR/summary.json (with colliders: each one's peak force and
deepest particle left inside), prints a closing summary, and exits 1 if a
step failed the health check (non-finite values, a speed over guard.max_speed,
particles outside the domain): the run stops there and the summary holds the
report. A failure the keyframe control caused is not the scene's: the keyframe
is released, the step taken again and the run goes on (the summary's notices
say so), unless --stop-on-keyframe-failure. Late and unreachable keyframes
are printed as they are known. With --mcap the
messages sim_node would publish (points, /clock, /slime_sim/rms,
kinetic_energy, keyframe_points, status, and a scene's colliders' markers and
wrenches) go to an MCAP file as rosbag2 writes
them, serialized by rclpy without a running graph; --rrd writes a rerun file.
With --surface the slime's surface is reconstructed at the scene's surface.rate
and written (and recorded); a scene with a camera block records its images too.
Both need the packages of requirements/all.txt."""
import argparse
import json
import math
import os
import resource
import sys
import time

import numpy as np
from tqdm import tqdm

from slime_ros.logs.mcap_settings import CHUNK_BYTES, COMPRESSIONS, MIN_CHUNK_BYTES
from slime_ros.offline.progress_bars import Bars
from slime_ros.offline.surface_files import SurfaceWriter
from solver.frame import KeyframeReached, Notice, describe_notice, describe_reached
from solver import footprint
from solver.footprint import parse_bytes
from solver.health import UnstableError, describe
from solver.keyframes.keyframe import KeyframeError
from solver.quality import PRESETS
from solver.scene import SceneError, load_scene
from solver.simulation import Simulation
from solver.spawn import SpawnError
from solver.threads import Tuner


def parse_args(argv):
    p = argparse.ArgumentParser(prog='slime-sim', description=__doc__.splitlines()[0])
    p.add_argument('scene', help='scene file (YAML), e.g. config/scenes/default.yaml')
    p.add_argument('--quality', choices=tuple(PRESETS),
                   help="the scene's quality preset in place of its own (the time keys and control gains the scene "
                        'leaves out; fast: half the particles; docs/performance.md gives their error and cost)')
    p.add_argument('--steps', type=int, help="steps to run (default: the scene's time.steps)")
    p.add_argument('--out', default='runs/latest', help='output directory (default: runs/latest)')
    p.add_argument('--summary-json', help='where to write the summary (default: OUT/summary.json)')
    p.add_argument('--save-every', type=int, default=10, help='keep positions every K steps (default 10)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--mcap', help="record what sim_node would publish to this MCAP file (needs rclpy's serializer)")
    p.add_argument('--mcap-compression', default=COMPRESSIONS[0], choices=COMPRESSIONS,
                   help=f'MCAP chunk compression (default {COMPRESSIONS[0]})')
    p.add_argument('--chunk-bytes', type=int, default=CHUNK_BYTES,
                   help=f'MCAP chunk size in uncompressed bytes; a crash loses at most one chunk (default '
                        f'{CHUNK_BYTES})')
    p.add_argument('--rrd', help='record the run to this rerun .rrd file')
    p.add_argument('--surface', nargs='?', const='npz', choices=('npz', 'ply'),
                   help="reconstruct the slime's surface at the scene's surface.rate (or --surface-rate) and write "
                        'the meshes: npz (default) to OUT/surfaces.npz, ply one OUT/surfaces/step_NNNNNN.ply each; '
                        '--mcap and --rrd record them too')
    p.add_argument('--camera', help='a camera file (config/cameras/*.yaml) in place of the scene\'s camera block: its '
                                    'depth images are recorded (needs --mcap or --rrd)')
    p.add_argument('--surface-rate', type=float,
                   help="surfaces per simulated second (default: the scene's surface.rate, else 10)")
    p.add_argument('--dry-run', action='store_true',
                   help='print the estimate (particles, memory by part, ms per step) and whether it fits, then '
                        'stop: exit 0 if the run would start, 2 if it would be refused')
    p.add_argument('--max-memory', type=memory_argument,
                   help='refuse a run whose estimate is over this (e.g. 8G, 500M; default: the memory available)')
    p.add_argument('--stop-on-keyframe-failure', action='store_true',
                   help='stop (exit 1) when a step fails its health check because of the keyframe control, '
                        'instead of releasing that keyframe and going on')
    args = p.parse_args(argv)
    if args.chunk_bytes < MIN_CHUNK_BYTES:
        p.error(f'--chunk-bytes must be at least {MIN_CHUNK_BYTES}')
    if args.steps is not None and args.steps < 1:
        p.error('--steps must be at least 1')
    if args.save_every < 1:
        p.error('--save-every must be at least 1')
    if args.surface_rate is not None and not 0.0 < args.surface_rate <= 1000.0:
        p.error('--surface-rate must be in (0, 1000] surfaces per simulated second')
    if args.surface_rate is not None and not args.surface:
        p.error('--surface-rate needs --surface')
    if args.camera and not (args.mcap or args.rrd):
        p.error('--camera needs --mcap or --rrd: its images are recorded')
    return args


def memory_argument(text):
    """argparse's type for --max-memory (slime-sim, slime-batch): footprint.parse_bytes, its message kept."""
    try:
        return parse_bytes(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def estimate(scene, steps, args):
    """The run's footprint (its trajectory too), told on stderr, or with --dry-run as a table on stdout;
    TooBig if it does not fit."""
    fp = footprint.estimate(scene, frames_kept=frames_kept(steps, args.save_every))
    if args.dry_run:
        print(f'{scene.name}: {fp.describe()}')
        print(f'  {"B per particle":>14}  part')
        for part in fp.parts:
            print(f'  {part.bytes:14.1f}  {part.name}')
        for name, size in fp.fixed.items():
            print(f'  {footprint.human(size):>14}  {name}')
        available = footprint.available_bytes()
        print(f'  available: {footprint.human(available) if available else "unknown"}'
              + (f', limit {footprint.human(args.max_memory)}' if args.max_memory else ''))
    else:
        print(f'slime-sim: {scene.name}: {fp.describe()}', file=sys.stderr)
    footprint.check(fp, scene, args.max_memory)
    return fp


def peak_rss():
    """This process's peak resident memory (bytes): the kernel's VmHWM of its own address space. getrusage's
    ru_maxrss would do but for one thing: it keeps the high-water mark of the process it was forked from, so
    slime-sim started from a big process (a test runner of 740 MB) read 770 MB for a 200 MB run."""
    try:
        with open('/proc/self/status') as f:
            return next(int(line.split()[1]) * 1024 for line in f if line.startswith('VmHWM:'))
    except (OSError, StopIteration, ValueError):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # KiB on Linux


def views_for(scene, sim, surface=None, surface_rate=None, recorded=False, camera_file=None):
    """The run's Views (surface, camera), or None: built when surfaces are written (`surface`: npz or ply), or
    for a scene with a surface or camera block (or a camera file) when the run is recorded (what sim_node would
    publish); none otherwise, so none is computed. A SceneError names a camera that cannot be used."""
    shown = scene.surface is not None or scene.camera is not None or camera_file
    if not (surface or (recorded and shown)):
        return None
    from solver.surface.settings import scene_surface_rate
    from solver.surface.views import Views
    rate = (surface_rate or scene_surface_rate(scene, 10.0)) if surface else None
    return Views(scene, sim.model, rate, camera_file, with_camera=bool(recorded))  # images only where recorded


def views_shown(views):
    """outputs.view_keys of a run with these Views (None: none)."""
    from slime_ros.topics.outputs import view_keys
    return view_keys(views is not None and views.surface_rate > 0, views.camera if views is not None else None)


def run_log(args, sim, views=None):
    """The RunLog and a per-frame callback that records to it, or (None, None) without --mcap/--rrd."""
    if not (args.mcap or args.rrd):
        return None, None
    from slime_ros.logs.run_log import RunLog
    from slime_ros.topics.outputs import StepOutputs
    shapes = sim.colliders.describe() if sim.colliders is not None else ()
    log = RunLog(args.mcap, args.rrd, args.mcap_compression, args.chunk_bytes, radius=0.5 * sim.model.spacing,
                 colliders=shapes, views=views_shown(views))
    outputs = StepOutputs(colliders=shapes)
    return log, lambda frame: log.frame(outputs, frame)


def trajectory_arrays(saved):
    """positions (frames x particles x 3); when the scene's spawns changed the count, each frame padded with
    NaN to the largest, and counts (particles in each frame: the first counts[k] rows are real)."""
    counts = [len(p) for p in saved]
    if len(set(counts)) == 1:
        return {'positions': np.asarray(saved)}
    padded = np.full((len(saved), max(counts), 3), np.nan, dtype=np.float32)
    for k, p in enumerate(saved):
        padded[k, :len(p)] = p
    return {'positions': padded, 'counts': np.asarray(counts)}


def frames_kept(steps, save_every):
    """How many positions run() keeps at most: step 0, every save_every-th, and the last."""
    return steps // save_every + 2


def run(sim, steps, save_every, progress=True, on_frame=None, tune_threads=True, threads=None, views=None):
    """Step a simulation; return (summary dict, saved steps, the saved positions: a list of N x 3, N changing
    with the scene's spawns; trajectory_arrays makes them one array). tune_threads: the Tuner picks
    the thread count of each step (else `threads` throughout); threads: the most it uses (default: numba's
    all); views: a solver.surface.views.Views that adds the surface and camera to the frames due."""
    scene = sim.scene
    warm = sim.warm_up()
    prepared = sim.prepare()  # before the clock, as sim_node does: the rate counts the steps
    frame = sim.frame()
    saved_steps, saved = [0], [frame.positions]
    max_speed, unstable, spawn_failed = 0.0, None, None
    contacts = {}  # collider name -> {'peak_force': N, 'max_penetration': m}
    substeps, reached, notices, redone = [], [], [], 0
    tuner = Tuner(threads) if tune_threads else Tuner(threads, every=math.inf, trials=0)
    start = time.perf_counter()
    for _ in tqdm(range(steps), desc=scene.name, unit='step', disable=not progress, mininterval=1.0):
        tuner.choose()
        began = time.perf_counter()
        try:
            frame = sim.step()
        except UnstableError as exc:
            unstable = exc.report
            break
        except SpawnError as exc:  # one of the scene's spawns cannot be done (outside the walls, in a collider)
            spawn_failed = str(exc)
            break
        tuner.record(time.perf_counter() - began, frame.substeps)
        if views is not None:
            views.add(frame)
        substeps.append(frame.substeps)
        redone += frame.redone
        reached += [e.fields() for e in frame.events if isinstance(e, KeyframeReached)]
        for notice in (e for e in frame.events if isinstance(e, Notice)):
            notices.append({'kind': notice.kind, 'step': frame.step, 'time': frame.time, **notice.fields()})
            if progress:  # as it is known; without a progress bar, main prints them at the end
                tqdm.write(f'  step {frame.step}: {describe_notice(notices[-1])}')
        max_speed = max(max_speed, float(frame.fields['speed'].max()))
        for r in frame.reports.get('colliders', ()):
            seen = contacts.setdefault(r.name, {'peak_force': 0.0, 'max_penetration': 0.0})
            seen['peak_force'] = max(seen['peak_force'], float(np.linalg.norm(r.force)))
            seen['max_penetration'] = max(seen['max_penetration'], r.penetration)
            seen['final_force'] = list(r.force)
        if on_frame is not None:
            on_frame(frame)
        if frame.step % save_every == 0 or frame.step == steps:
            saved_steps.append(frame.step)
            saved.append(frame.positions)
    wall = time.perf_counter() - start
    done = frame.step
    summary = {
        'scene': scene.source, 'name': scene.name, 'quality': scene.quality,
        'integrator': scene.time.integrator, 'particles': sim.model.count,
        'effects': sim.effect_names(), 'steps': done, 'dt': sim.dt, 'simulated_seconds': frame.time,
        'wall_seconds': wall, 'warm_up_seconds': warm,
        'prepare_seconds': prepared, 'steps_per_second': done / wall if wall else None,
        'simulated_seconds_per_wall_second': frame.time / wall if wall else None,
        'max_speed': max_speed, 'final_kinetic_energy': frame.kinetic_energy,
        'unstable': unstable, 'spawn_failed': spawn_failed, 'steps_redone': redone, 'notices': notices,
        'substeps': {'mean': float(np.mean(substeps)), 'max': int(max(substeps))} if substeps else None,
        'steps_by_thread_count': {str(k): v for k, v in sorted(tuner.used.items())},
        'capped_speeds_last_step': frame.capped,
        'ms_per_step_by_part': {k: 1e3 * v / max(done, 1) for k, v in sim.seconds.items()},
    }
    if views is not None:
        summary['views'] = views.summary()
    if contacts:
        summary['colliders'] = {name: {'peak_force_n': c['peak_force'], 'final_force_n': c.get('final_force'),
                                       'max_penetration_spacings': c['max_penetration'] / sim.model.spacing}
                                for name, c in contacts.items()}
    sampling = sim.keyframe_sampling()
    if sampling:
        summary['keyframes'] = {'reached': reached, 'character_kept': frame.metrics.get('character_kept', 1.0),
                                'sampling': sampling}
    return summary, np.array(saved_steps), saved


def both(record, writer):
    """One per-frame callback of the recorder and the surface writer (either may be None)."""
    calls = [c for c in (record, writer) if c is not None]
    return (lambda frame: [c(frame) for c in calls]) if calls else None


def main(argv=None):
    """slime-sim; Ctrl-C (SIGINT) at any moment ends it with exit 130 and one line, whatever was recorded
    finished (run's and the log's finally blocks)."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        print('slime-sim: interrupted', file=sys.stderr)
        return 130


def _main(argv):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scene = load_scene(args.scene, args.quality)
    except SceneError as exc:
        print(f'slime-sim: {exc}', file=sys.stderr)
        return 2
    steps = args.steps or scene.time.steps
    try:
        fp = estimate(scene, steps, args)
    except footprint.TooBig as exc:
        print(f'slime-sim: {exc}', file=sys.stderr)
        return 2
    if args.dry_run:
        print('  fits: the run would start')
        return 0
    bars = Bars(not args.no_progress)
    try:
        sim = Simulation(scene, bars)
    except SceneError as exc:
        print(f'slime-sim: {exc}', file=sys.stderr)
        return 2
    except KeyframeError as exc:  # a scene keyframe that cannot be used with these bodies (its volume, its mesh)
        print(f'slime-sim: {scene.source}: {exc}', file=sys.stderr)
        return 2
    sim.stop_on_keyframe_failure = args.stop_on_keyframe_failure
    try:
        views = views_for(scene, sim, args.surface, args.surface_rate, args.mcap or args.rrd, args.camera)
    except SceneError as exc:
        print(f'slime-sim: {exc}', file=sys.stderr)
        return 2
    try:
        log, record = run_log(args, sim, views)
    except ImportError as exc:
        print(f'slime-sim: --mcap and --rrd need the packages of requirements/all.txt (ROS 2 wheels, mcap, '
              f'rerun-sdk): {exc}', file=sys.stderr)
        return 2
    writer = SurfaceWriter(args.out, args.surface) if args.surface else None
    try:
        summary, saved_steps, saved = run(sim, steps, args.save_every, progress=not args.no_progress,
                                          on_frame=both(record, writer), views=views)
    finally:
        if log is not None:
            log.finish()
    summary['estimate'] = fp.summary()
    summary['peak_rss_bytes'] = peak_rss()
    if writer is not None:
        summary['surfaces'] = writer.finish()
    if log is not None:
        summary.update({k: v for k, v in log.paths().items() if v})
    os.makedirs(args.out, exist_ok=True)
    trajectory = os.path.join(args.out, 'trajectory.npz')
    np.savez_compressed(trajectory, steps=saved_steps, dt=scene.time.dt, **trajectory_arrays(saved))
    summary['trajectory'] = trajectory
    summary_path = args.summary_json or os.path.join(args.out, 'summary.json')
    os.makedirs(os.path.dirname(os.path.abspath(summary_path)), exist_ok=True)
    with open(summary_path, 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
    print(f"{summary['name']}: {summary['particles']} particles, {summary['steps']} steps "
          f"({summary['simulated_seconds']:.3f} s simulated) in {summary['wall_seconds']:.1f} s wall "
          f"+ {summary['warm_up_seconds']:.1f} s JIT warm-up + {summary['prepare_seconds']:.1f} s the first step's set-up")
    print(f"  {summary['steps_per_second']:.1f} steps/s = {summary['simulated_seconds_per_wall_second']:.3f} "
          f"simulated s per wall s; max speed {summary['max_speed']:.3f} m/s")
    for hit in summary.get('keyframes', {}).get('reached', []):
        print(f'  {describe_reached(hit)}')
    for name, c in summary.get('colliders', {}).items():
        print(f"  collider {name!r}: peak force {c['peak_force_n']:.3g} N, deepest particle left inside "
              f"{c['max_penetration_spacings']:.2g} spacings")
    for notice in summary['notices'] if args.no_progress else ():
        print(f"  step {notice['step']}: {describe_notice(notice)}")
    print(f'  trajectory: {trajectory}\n  summary:    {summary_path}')
    if summary['unstable'] is not None:
        print(f"slime-sim: unstable at {describe(summary['unstable'])}; the run stopped there "
              f"(the report is in {summary_path})", file=sys.stderr)
        return 1
    if summary['spawn_failed'] is not None:
        print(f"slime-sim: a spawn of the scene failed after step {summary['steps']}: {summary['spawn_failed']}; the run "
              'stopped there', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
