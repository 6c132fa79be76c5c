"""Every stability case runs under both integrators (issue 26): the case's time.integrator is replaced in whatever
Simulation it builds, from a dict, a scene file or slime-sim, so that no case is left to the explicit one."""
from dataclasses import replace

import pytest

from solver.schema import Params
from solver.simulation import Simulation


@pytest.fixture(autouse=True, params=['explicit', 'sweeps'])
def integrator(request, monkeypatch):
    build = Simulation.__init__

    def under(self, scene):
        build(self, replace(scene, time=Params(scene.time, integrator=request.param)))
    monkeypatch.setattr(Simulation, '__init__', under)
    return request.param
