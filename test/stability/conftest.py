"""Every stability case runs under both integrators (issue 26) and at the fast quality preset (issue 40): the
case's time.integrator is replaced in whatever Simulation it builds, from a dict, a scene file or slime-sim, so
that no case is left to one of them. A case on the default scene (sweeps, its explicit limits off) runs on
explicit with the limits of its explicit reference, config/scenes/default_explicit.yaml, as that scene has them;
at `fast` every case takes the preset's integrator, substeps, sweeps and adaptive limits at its own dt, and its
bodies are sampled at the preset's coarser spacing: but a case marked own_sampling (it counts its particles or
its strays) keeps its spacing, and one marked own_stepping (it compares its own time settings) its time keys."""
from dataclasses import replace

import pytest

from solver.quality import PRESETS
from solver.scene import load_scene, scene_from_dict
from solver.schema import Params
from solver.simulation import Simulation

REFERENCE = load_scene('config/scenes/default_explicit.yaml').time
FAST = scene_from_dict({'quality': 'fast', 'spacing': 0.01, 'bodies': [{'shape': 'sphere', 'radius': 0.02}],
                        'time': {'dt': 0.01}, 'effects': {'gravity': {}}}).time


def stepped(time, integrator):
    if integrator == 'fast':
        return Params(FAST, dt=time.dt, steps=time.steps, cfl=time.cfl)
    if integrator == 'explicit' and time.integrator == 'sweeps':
        return Params(time, integrator='explicit', substeps=REFERENCE.substeps, adaptive=REFERENCE.adaptive)
    return Params(time, integrator=integrator)


@pytest.fixture(autouse=True, params=['explicit', 'sweeps', 'fast'])
def integrator(request, monkeypatch):
    build = Simulation.__init__
    own = {m.name for m in request.node.iter_markers()}
    fast = request.param == 'fast'
    coarser = PRESETS['fast']['spacing_scale'] if fast and 'own_sampling' not in own else 1.0
    mode = 'sweeps' if fast and 'own_stepping' in own else request.param

    def under(self, scene, *args, **kwargs):
        build(self, replace(scene, time=stepped(scene.time, mode), spacing=scene.spacing * coarser), *args, **kwargs)
    monkeypatch.setattr(Simulation, '__init__', under)
    return request.param
