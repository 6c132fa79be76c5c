"""The surface and the camera on the frames they are due on, at their rates of simulated time; a scene without
them builds and imports none of it; a bad camera is refused naming the key."""
import subprocess
import sys

import numpy as np
import pytest
from simhelpers import scene

from solver.schema import SceneError
from solver.simulation import Simulation
from solver.surface.views import Views

BALL = [{'shape': 'sphere', 'center': [0.0, 0.0, 0.06], 'radius': 0.05}]
FALLING = {'gravity': {}, 'boundary': {'box': {'min': [-0.5, -0.5, 0.0], 'max': [0.5, 0.5, 1.0]}}}
CAMERA = {'position': [0.0, -0.4, 0.1], 'look_at': [0.0, 0.0, 0.05], 'width': 80, 'height': 60, 'fx': 70.0,
          'fy': 70.0, 'rate': 20.0}


def run(steps, effects=FALLING, **top):
    sc = scene(BALL, effects, dt=1 / 60, **top)
    sim = Simulation(sc)
    views = Views(sc, sim.model)
    return views, [views.add(sim.step()) for _ in range(steps)]


def test_surfaces_come_at_the_surface_rate_and_follow_the_body():
    views, frames = run(30, surface={'rate': 10.0})
    carrying = [f for f in frames if 'surface' in f.reports]
    assert [f.step for f in carrying] == [1, 6, 12, 18, 24, 30]  # the first step of each 0.1 s
    for f in carrying:  # the mesh is where the particles are: its bounds within a spacing of theirs
        lo, hi = f.reports['surface'].vertices.min(axis=0), f.reports['surface'].vertices.max(axis=0)
        assert np.abs(lo - f.positions.min(axis=0)).max() < 0.01 and np.abs(hi - f.positions.max(axis=0)).max() < 0.01
    assert 'camera' not in frames[0].reports and views.summary()['surfaces'] == 6


def test_a_camera_alone_makes_surfaces_for_its_images_but_publishes_none():
    views, frames = run(12, camera=CAMERA)
    images = [f.reports['camera'] for f in frames if 'camera' in f.reports]
    assert len(images) == 5 and not any('surface' in f.reports for f in frames)  # 20 per s: steps 1, 3, 6, 9, 12
    depth = images[-1].depth
    assert depth.shape == (60, 80) and np.isfinite(depth).any() and np.isnan(depth).any()
    seen = depth[np.isfinite(depth)]  # the ball's near side, 0.4 m away less its radius
    assert 0.3 < seen.min() < 0.37 and seen.max() < 0.45
    assert views.summary()['images'] == 5 and views.summary()['surfaces'] == 5


def test_a_live_surface_rate_takes_effect_on_the_next_frames():
    sc = scene(BALL, FALLING, dt=1 / 60, surface={'rate': 10.0})
    sim = Simulation(sc)
    views = Views(sc, sim.model, surface_rate=0.0)
    assert not any('surface' in views.add(sim.step()).reports for _ in range(12))
    views.surface_rate = 30.0
    assert sum('surface' in views.add(sim.step()).reports for _ in range(12)) in (6, 7)  # 0.2 s at 30 per s,
    # and the period the change fell in


@pytest.mark.parametrize('camera,reason', [
    ({**CAMERA, 'fx': 0.0}, r'camera\.fx'),
    ({**CAMERA, 'width': 100000, 'height': 100000}, 'width'),
    ({**CAMERA, 'position': [float('nan'), 0.0, 0.0]}, 'position'),
    ({**CAMERA, 'orientation': [1.0, 0.0, 0.0, 0.0]}, 'either look_at'),
    ({**CAMERA, 'look_at': None}, 'either look_at'),
    ({**CAMERA, 'lens': 1}, 'unknown key; valid keys here: position, look_at'),
])
def test_a_bad_camera_is_refused_naming_the_key(camera, reason):
    with pytest.raises(SceneError, match=reason):
        sc = scene(BALL, FALLING, dt=1 / 60, camera=camera)
        Views(sc, Simulation(sc).model)


def test_the_default_principal_point_is_the_image_centre():
    """An icosphere dead ahead (mirror-symmetric in x and z) fills a mask symmetric left-right and up-down:
    cx, cy at (size - 1) / 2, the middle of pixel centres at whole coordinates."""
    import trimesh
    from solver.surface.reconstruct import Surface
    from solver.surface.settings import CAMERA as BLOCK
    from solver.schema import check_section
    from solver.surface.views import Camera
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    v, f = np.asarray(ball.vertices), np.asarray(ball.faces)
    surface = Surface(v, f, np.zeros(len(f), np.int64), np.zeros(len(v), np.float32), 0.01)
    camera = Camera(check_section({**CAMERA, 'position': [0.0, -0.4, 0.0], 'look_at': [0.0, 0.0, 0.0]}, BLOCK,
                                  '<test>', 'camera'), '<test>')
    hit = np.isfinite(camera.image(surface).depth)
    assert hit.sum() > 100 and (hit == hit[:, ::-1]).all() and (hit == hit[::-1, :]).all()


def test_a_camera_looking_straight_down_takes_another_up():
    down = {**CAMERA, 'position': [0.0, 0.0, 0.5], 'look_at': [0.0, 0.0, 0.0]}
    with pytest.raises(SceneError, match='parallel'):
        sc = scene(BALL, FALLING, dt=1 / 60, camera=down)
        Views(sc, Simulation(sc).model)
    views, frames = run(1, camera={**down, 'up': [0.0, 1.0, 0.0]})
    depth = frames[0].reports['camera'].depth
    assert 0.38 < np.nanmin(depth) < 0.41  # the ball's top, 11 cm up, from 0.5 m


def test_a_scene_without_surface_or_camera_imports_none_of_them():
    code = ('import sys\nfrom solver.simulation import Simulation\n'
            "sim = Simulation.from_file('config/scenes/default.yaml')\nsim.step()\n"
            "print(sorted(m for m in sys.modules if m.startswith(('solver.surface.', 'pysplashsurf'))))\n")
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "['solver.surface.settings']"  # the scene's schema, nothing that computes
