"""Every stability case runs under both integrators (issue 26): the case's time.integrator is replaced in whatever
Simulation it builds, from a dict, a scene file or slime-sim, so that no case is left to one of them. A case on
the default scene (sweeps, its explicit limits off) runs on explicit with the limits of its explicit reference,
config/scenes/default_explicit.yaml, as that scene has them."""
from dataclasses import replace

import pytest

from solver.scene import load_scene
from solver.schema import Params
from solver.simulation import Simulation

REFERENCE = load_scene('config/scenes/default_explicit.yaml').time


def stepped(time, integrator):
    if integrator == 'explicit' and time.integrator == 'sweeps':
        return Params(time, integrator='explicit', substeps=REFERENCE.substeps, adaptive=REFERENCE.adaptive)
    return Params(time, integrator=integrator)


@pytest.fixture(autouse=True, params=['explicit', 'sweeps'])
def integrator(request, monkeypatch):
    build = Simulation.__init__

    def under(self, scene, *args, **kwargs):
        build(self, replace(scene, time=stepped(scene.time, request.param)), *args, **kwargs)
    monkeypatch.setattr(Simulation, '__init__', under)
    return request.param
