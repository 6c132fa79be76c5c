"""Set-up progress: the Simulation tells each body's slabs, a keyframe's fills and the warm-up's steps, each
stage's count reaching its total; the ticker calls its function while open and never after."""
import time
from contextlib import contextmanager

from solver.keyframes.mesh_fill import MAX_FILLS
from solver.progress import QUIET, ticking
from solver.scene import scene_from_dict
from solver.simulation import Simulation


class Recorder:
    def __init__(self):
        self.stages = []

    @contextmanager
    def stage(self, name, total=None):
        record = {'name': name, 'total': total, 'done': 0}
        self.stages.append(record)
        yield lambda k=1: record.__setitem__('done', record['done'] + k)


def test_the_simulation_tells_its_set_up_stages_and_each_reaches_its_total():
    scene = scene_from_dict({
        'spacing': 0.004, 'bodies': [{'shape': 'sphere', 'center': [0, 0, 0.1], 'radius': 0.05},
                                     {'shape': 'box', 'center': [0.2, 0, 0.1], 'size': [0.02, 0.02, 0.02]}],
        'time': {'dt': 0.002}, 'effects': {'gravity': {}, 'shape_matching': {}},
        'keyframes': [{'id': 'star', 'mesh': '../meshes/star.stl', 'time': 0.5, 'fit_volume': True}]},
        base_dir='config/scenes')
    progress = Recorder()
    sim = Simulation(scene, progress)
    sim.warm_up()
    names = [s['name'] for s in progress.stages]
    assert names[:3] == ['sampling body 0 (sphere)', 'sampling body 1 (box)', "keyframe 'star': filling its mesh "
                                                                              '(lattice fills)']
    assert names[-1].startswith('JIT warm-up: ')
    sim.step()
    assert progress.stages[-1]['name'].startswith('the first step')
    sim.step()
    assert len(progress.stages) == len(names) + 1  # only the first
    ball, box, star, warm = progress.stages[0], progress.stages[1], progress.stages[2], progress.stages[-2]
    assert ball['done'] == ball['total'] == 26 and box['done'] == box['total'] == 5  # x rows of each lattice
    assert star['total'] is None and 1 <= star['done'] <= MAX_FILLS  # the spacing search: a fill per try
    assert warm['done'] == warm['total'] == 8  # a tiny copy's keyframe 4 steps in, and as many after it


def test_quiet_tells_nothing_and_costs_nothing():
    with QUIET.stage('anything', 10) as advance:
        assert advance(5) is None


def test_ticking_calls_while_open_and_never_after():
    calls = []
    with ticking(0.05, lambda: calls.append(time.monotonic())):
        time.sleep(0.3)
    seen = len(calls)
    time.sleep(0.15)
    assert 3 <= seen == len(calls)
