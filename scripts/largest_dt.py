"""The largest output step a scene tolerates, and how far its look is from the converged run.

    .venv/bin/python scripts/largest_dt.py [SCENE] [--dts 0.0166667 0.0333333 ...] [--seconds 0.7]
                                           [--finest 0.002]

Each run simulates the same span of time with only time.dt changed (the
material is in seconds; keyframe steps are converted to times, so the
keyframe stays at the same moment). The table gives, per dt, whether it
finished, the step and check that failed if not, the largest speed, the
keyframe RMS, and the Chamfer distance of the final shape to the run at
--finest (in spacings): how far the look is from the converged one."""
import argparse
import math
import os
import sys
from dataclasses import replace

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from solver.frame import KeyframeReached  # noqa: E402
from solver.health import UnstableError  # noqa: E402
from solver.metrics import chamfer  # noqa: E402
from solver.scene import load_scene  # noqa: E402
from solver.schema import Params  # noqa: E402
from solver.simulation import Simulation  # noqa: E402


def trial(base, dt, seconds):
    keyframes = [replace(kf, step=None, time=kf.target_time(base.time.dt)) for kf in base.keyframes]
    sim = Simulation(replace(base, time=Params(base.time, dt=dt), keyframes=keyframes))
    top, reached, frame = 0.0, [], sim.frame()
    try:
        for _ in range(int(math.ceil(seconds / dt - 1e-9))):
            frame = sim.step()
            top = max(top, float(frame.fields['speed'].max()))
            reached += [e.fields() for e in frame.events if isinstance(e, KeyframeReached)]
    except UnstableError as exc:
        return {'dt': dt, 'ok': False, 'failed': str(exc), 'max_speed': top}, None
    return {'dt': dt, 'ok': True, 'failed': '', 'max_speed': top,
            'rms_spacings': reached[0]['rms_spacings'] if reached else None}, frame.positions


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('scene', nargs='?', default='config/scenes/default.yaml')
    p.add_argument('--dts', type=float, nargs='+', default=[0.0166667, 0.0333333, 0.05, 0.1, 0.2])
    p.add_argument('--seconds', type=float, default=0.7)
    p.add_argument('--finest', type=float, default=0.002, help='the converged run to compare with (s)')
    args = p.parse_args()
    base = load_scene(args.scene)
    _, converged = trial(base, args.finest, args.seconds)
    for dt in args.dts:
        row, shape = trial(base, dt, args.seconds)
        rms = f"{row['rms_spacings']:.2f}" if row.get('rms_spacings') is not None else '-'
        away = f'{chamfer(shape, converged) / base.spacing:.2f}' if shape is not None else '-'
        print(f"dt {dt:.4f}: {'ok' if row['ok'] else 'FAILED'}  max speed {row['max_speed']:.3f} m/s  "
              f"keyframe RMS {rms} spacings  final shape {away} spacings from dt {args.finest:g}  {row['failed']}",
              flush=True)


if __name__ == '__main__':
    main()
