"""slime-sim: run a scene headless, without ROS, and leave its results on disk.

    slime-sim SCENE [--steps N] [--out DIR] [--summary-json PATH] [--save-every K] [--mcap PATH]

Writes DIR/trajectory.npz (positions every K steps, float32, particles in
step-0 order) and DIR/summary.json, prints a closing summary, and exits 1 if a
step produced a non-finite value (the run stops there). With --mcap (needs the
ROS wheels for rclpy's serializer, no running graph) every step's `points`
PointCloud2 and `/clock` go to an MCAP file as rosbag2 writes them."""
import argparse
import json
import os
import sys
import time

import numpy as np
from tqdm import tqdm

from solver.metrics import kinetic_energy
from solver.scene import SceneError, load_scene
from solver.simulation import Simulation


def parse_args(argv):
    p = argparse.ArgumentParser(prog='slime-sim', description=__doc__.splitlines()[0])
    p.add_argument('scene', help='scene file (YAML), e.g. config/scenes/default.yaml')
    p.add_argument('--steps', type=int, help="steps to run (default: the scene's time.steps)")
    p.add_argument('--out', default='runs/latest', help='output directory (default: runs/latest)')
    p.add_argument('--summary-json', help='where to write the summary (default: OUT/summary.json)')
    p.add_argument('--save-every', type=int, default=10, help='keep positions every K steps (default 10)')
    p.add_argument('--no-progress', action='store_true', help='no progress bar')
    p.add_argument('--mcap', help='also record points and /clock to this MCAP file (needs rclpy)')
    args = p.parse_args(argv)
    if args.steps is not None and args.steps < 1:
        p.error('--steps must be at least 1')
    if args.save_every < 1:
        p.error('--save-every must be at least 1')
    return args


def mcap_sink(path):
    """A callback that records a Frame to MCAP, and the recorder (to finish)."""
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock

    from slime_ros import messages
    from slime_ros.recording import McapRecorder
    recorder = McapRecorder(path)

    def record(frame):
        t_ns = int(round(frame.time * 1e9))
        recorder.write('/points', 'sensor_msgs/msg/PointCloud2',
                       serialize_message(messages.frame_to_cloud(frame, 'world')), t_ns)
        recorder.write('/clock', 'rosgraph_msgs/msg/Clock', serialize_message(Clock(clock=messages.stamp(frame.time))),
                       t_ns)
    return record, recorder


def run(scene, steps, save_every, progress=True, on_frame=None):
    """Step a scene; return (summary dict, saved steps, saved positions)."""
    sim = Simulation(scene)
    warm = sim.warm_up()
    saved_steps, saved = [0], [sim.frame().positions]
    max_speed, bad_step = 0.0, None
    start = time.perf_counter()
    for _ in tqdm(range(steps), desc=scene.name, unit='step', disable=not progress, mininterval=1.0):
        frame = sim.step()
        if not frame.is_finite():
            bad_step = frame.step
            break
        max_speed = max(max_speed, float(frame.fields['speed'].max()))
        if on_frame is not None:
            on_frame(frame)
        if frame.step % save_every == 0 or frame.step == steps:
            saved_steps.append(frame.step)
            saved.append(frame.positions)
    wall = time.perf_counter() - start
    done = sim.step_index
    summary = {
        'scene': scene.source, 'name': scene.name, 'particles': sim.model.count,
        'effects': list(sim.effects), 'steps': done, 'dt': sim.dt, 'simulated_seconds': sim.time,
        'wall_seconds': wall, 'warm_up_seconds': warm, 'steps_per_second': done / wall if wall else None,
        'simulated_seconds_per_wall_second': sim.time / wall if wall else None,
        'max_speed': max_speed, 'final_kinetic_energy': kinetic_energy(sim.model.mass, sim.v),
        'non_finite_step': bad_step, 'capped_speeds_last_step': int(sim.capped),
        'ms_per_step_by_part': {k: 1e3 * v / max(done, 1) for k, v in sim.seconds.items()},
    }
    if sim.control is not None:
        summary['keyframes'] = {
            'reached': sim.control.reached,
            'character_kept': sim.control.character_kept(),
            'sampling': {kf.id: info for kf, _, info in sim.control.schedule.ordered()},
        }
    return summary, np.array(saved_steps), np.stack(saved)


def main(argv=None):
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scene = load_scene(args.scene)
    except SceneError as exc:
        print(f'slime-sim: {exc}', file=sys.stderr)
        return 2
    steps = args.steps or scene.time.steps
    record, recorder = None, None
    if args.mcap:
        try:
            record, recorder = mcap_sink(args.mcap)
        except ImportError as exc:
            print(f'slime-sim: --mcap needs the ROS 2 wheels (rclpy): {exc}; install requirements/all.txt',
                  file=sys.stderr)
            return 2
    try:
        summary, saved_steps, saved = run(scene, steps, args.save_every, progress=not args.no_progress,
                                          on_frame=record)
    finally:
        if recorder is not None:
            recorder.finish()
    if recorder is not None:
        summary['mcap'] = args.mcap
    os.makedirs(args.out, exist_ok=True)
    trajectory = os.path.join(args.out, 'trajectory.npz')
    np.savez_compressed(trajectory, steps=saved_steps, positions=saved, dt=scene.time.dt)
    summary['trajectory'] = trajectory
    summary_path = args.summary_json or os.path.join(args.out, 'summary.json')
    os.makedirs(os.path.dirname(os.path.abspath(summary_path)), exist_ok=True)
    with open(summary_path, 'w', encoding='utf-8') as f:
        json.dump(summary, f, indent=2)
    print(f"{summary['name']}: {summary['particles']} particles, {summary['steps']} steps "
          f"({summary['simulated_seconds']:.3f} s simulated) in {summary['wall_seconds']:.1f} s wall "
          f"+ {summary['warm_up_seconds']:.1f} s JIT warm-up")
    print(f"  {summary['steps_per_second']:.1f} steps/s = {summary['simulated_seconds_per_wall_second']:.3f} "
          f"simulated s per wall s; max speed {summary['max_speed']:.3f} m/s")
    for hit in summary.get('keyframes', {}).get('reached', []):
        print(f"  keyframe {hit['keyframe']!r} at step {hit['step']}: RMS {hit['rms_spacings']:.2f} spacings, "
              f"Chamfer {hit['chamfer_spacings']:.2f} spacings")
    print(f'  trajectory: {trajectory}\n  summary:    {summary_path}')
    if summary['non_finite_step'] is not None:
        print(f"slime-sim: non-finite positions or velocities at step {summary['non_finite_step']}; "
              'the run stopped there (try a smaller time.dt or a lower sph.sound_speed)', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
