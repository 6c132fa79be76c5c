"""The demanding keyframes of test/stability/test_demanding_keyframes.py (far to the side, high above the
floor, upside down, a chain of three 0.1 s apart, each due 0.1 s after the start) on the default material
and step with a small ball: when each was announced late and by how much, its RMS at its time, and when it
was reached. docs/stability.md's table.

    .venv/bin/python scripts/demanding_keyframes.py [--late continue|release]
"""
import argparse
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, 'test'))
sys.path.insert(0, os.path.join(ROOT, 'test', 'stability'))
os.chdir(ROOT)

from simhelpers import demanding_scene  # noqa: E402
from test_demanding_keyframes import CASES  # noqa: E402

from solver.frame import KeyframeReached  # noqa: E402
from solver.scene import scene_from_dict  # noqa: E402
from solver.simulation import Simulation  # noqa: E402


def run(keyframes, late, steps=150):
    data = demanding_scene(keyframes, steps)
    data['control']['late'] = late
    sim = Simulation(scene_from_dict(data, source='<demanding>', base_dir='config/scenes'))
    rows = {kf['id']: {} for kf in keyframes}
    for _ in range(steps):
        frame = sim.step()
        for e in frame.events:
            if e.kind == 'keyframe_late' and e.details:
                rows[e.id]['expected'] = e.details['expected_lateness']
            elif isinstance(e, KeyframeReached):
                rows[e.keyframe]['at_time'] = e.rms_spacings
            elif e.kind == 'keyframe_reached_late':
                rows[e.id].update(after=e.details['lateness'], then=e.details['rms_spacings'])
    return rows


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument('--late', default='continue', choices=('continue', 'release'))
    late = p.parse_args().late
    for case, keyframes in CASES.items():
        for kf_id, r in run(keyframes, late).items():
            reached = (f"{r['after']:.2f} s | {r['then']:.2f}" if 'after' in r else 'never | -')
            print(f"| {case}: {kf_id} | {r.get('expected', float('nan')):.2f} s | {r['at_time']:.1f} | {reached} |")


if __name__ == '__main__':
    main()
