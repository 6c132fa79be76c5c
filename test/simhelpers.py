"""Helpers for the tests: small scenes built in code, so each test states the
physics it sets up."""
import copy

import numpy as np

from solver.scene import scene_from_dict
from solver.simulation import Simulation

UPSIDE_DOWN = [0.0, 1.0, 0.0, 0.0]  # a keyframe orientation: half a turn about x
FLOOR = {'box': {'min': [-1.0, -1.0, 0.0], 'max': [1.0, 1.0, 2.0]}, 'friction': 0.3, 'restitution': 0.0}


def scene(bodies, effects, dt=0.002, spacing=0.01, cfl=None, time=None, **top):
    data = {'spacing': spacing, 'bodies': copy.deepcopy(bodies), 'time': {'dt': dt, 'cfl': cfl, **(time or {})},
            'effects': copy.deepcopy(effects), **top}
    return scene_from_dict(data, source='<test>')


def simulate(bodies, effects, steps, **kw):
    sim = Simulation(scene(bodies, effects, **kw))
    frame = sim.frame()
    for _ in range(steps):
        frame = sim.step()
    return sim, frame


def best_fit_rms(a, b):
    """RMS distance between point sets a and b (paired by index) after the best
    rigid alignment of b onto a (Kabsch), to measure shape apart from pose."""
    a = a - a.mean(axis=0)
    b = b - b.mean(axis=0)
    u, _, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    r = u @ np.diag([1.0, 1.0, d]) @ vt
    return float(np.sqrt(np.mean(np.sum((b @ r - a) ** 2, axis=1))))


def keyframed_ball(steps, star='config/meshes/star.stl'):
    """A small ball (123 particles) dropped and steered into the star by step 20, as a scene mapping."""
    import os
    return {
        'name': 'small', 'spacing': 0.01, 'alpha': 0.5,
        'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.06], 'radius': 0.03}],
        'time': {'dt': 0.002, 'steps': steps},
        'effects': {'gravity': {}, 'sph': {}, 'shape_matching': {},
                    'boundary': {'box': {'min': [-0.2, -0.2, 0], 'max': [0.2, 0.2, 0.3]}}},
        'keyframes': [{'id': 'star', 'mesh': os.path.abspath(star), 'step': 20, 'fit_volume': True,
                       'position': [0, 0, 0.03]}],
    }


def record_keyframed_run(tmp, steps, *args):
    """Run keyframed_ball through slime-sim in `tmp` with extra arguments; returns tmp (out in tmp/o)."""
    import yaml

    from slime_ros.offline import runner
    scene = tmp / 'scene.yaml'
    scene.write_text(yaml.safe_dump(keyframed_ball(steps)))
    assert runner.main([str(scene), '--out', str(tmp / 'o'), '--no-progress', *args]) == 0
    return tmp


def run_steps(sim, n):
    """Take n steps; (the last Frame, every event of them in order)."""
    frame, events = sim.frame(), []
    for _ in range(n):
        frame = sim.step()
        events += frame.events
    return frame, events


def reached(events):
    """The keyframe_reached events' fields, in order."""
    return [e.fields() for e in events if e.kind == 'keyframe_reached']


def rerun_verify(path, home):
    """`rerun rrd verify` on a .rrd (the CLI of the rerun-sdk wheel), its first-run analytics notice written
    below `home`; (passed, what it printed)."""
    import os
    import subprocess
    import sys
    rerun = os.path.join(os.path.dirname(sys.executable), 'rerun')
    out = subprocess.run([rerun, 'rrd', 'verify', str(path)], capture_output=True, text=True, timeout=120,
                         env=dict(os.environ, HOME=str(home)))
    text = out.stdout + out.stderr
    return out.returncode == 0 and '1 file verified without error' in text, text


def rrd_rows(path):
    """entity path -> list of (record batch) of a .rrd, read with rerun's own reader."""
    from rerun.chunk import RrdReader
    rows = {}
    for chunk in RrdReader(str(path)).stream().collect().stream():
        rows.setdefault(chunk.entity_path, []).append(chunk.to_record_batch())
    return rows


def demanding_scene(keyframes, steps=150):
    """The default scene (its material, 1/60 s steps, its integrator, box) with a small ball (about 900
    particles) and `keyframes`."""
    import yaml
    with open('config/scenes/default.yaml', encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data['bodies'] = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.25], 'radius': 0.06}]
    data['keyframes'] = keyframes
    data['time']['steps'] = steps
    return data


def numpy_limit(x, v, points, normals, h, mu, e):
    """Speculative contact by the formula: a normal velocity below -depth / h becomes that plus e times the excess
    turned back, the tangential part cut by mu times the change (never past zero)."""
    v = v.astype(np.float64).copy()
    for p, n in zip(points, normals):
        depth = (x.astype(np.float64) - p) @ n
        vn = v @ n
        least = -np.maximum(depth, 0.0) / h
        hit = vn < least
        after = least + e * (least - vn)
        change = after - vn
        vt = v - vn[:, None] * n
        speed_t = np.linalg.norm(vt, axis=1)
        with np.errstate(divide='ignore', invalid='ignore'):
            scale = np.where(speed_t > mu * change, 1 - mu * change / speed_t, 0.0)
        v[hit] = scale[hit, None] * vt[hit] + after[hit, None] * n
    return v

