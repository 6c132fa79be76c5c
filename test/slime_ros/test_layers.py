"""slime_ros's layers import only downwards: solver < topics < logs < offline < batch, and ros over logs (ros
never imports offline or batch, nor they ros). Every import counts, absolute or relative, at the top of a module
or inside a function; the modules are read with ast, not imported."""
import os

import pytest

from importgraph import import_graph, imported

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ORDER = ('solver', 'slime_ros', 'topics', 'logs', 'offline', 'batch')  # 'slime_ros': the top package's __init__
MAY_IMPORT = {layer: set(ORDER[:i + 1]) for i, layer in enumerate(ORDER)}
MAY_IMPORT['ros'] = MAY_IMPORT['logs'] | {'ros'}
GRAPH = import_graph('slime_ros', 'solver', root=ROOT)


def layer(module):
    """'solver' for any solver module, 'slime_ros' for the top package itself, else X of slime_ros.X[...]."""
    parts = module.split('.')
    return parts[0] if parts[0] == 'solver' or len(parts) == 1 else parts[1]


def upward(graph):
    """(module, what it imports) for every import that goes to a layer the module's may not import."""
    return sorted((name, target) for name, targets in graph.items() for target in targets
                  if layer(target) not in MAY_IMPORT.get(layer(name), ()))


def test_every_module_is_in_a_layer_and_every_layer_has_modules():
    assert {layer(name) for name in GRAPH} == set(MAY_IMPORT)  # no module left flat in slime_ros/


def test_the_imports_are_seen():  # else an empty graph would pass the test below
    assert 'slime_ros.topics.messages' in GRAPH['slime_ros.topics.outputs']
    assert 'slime_ros.offline.runner' in GRAPH['slime_ros.batch.job']  # a lazy import inside a function
    assert {'slime_ros.logs.run_log', 'slime_ros.topics.outputs'} <= GRAPH['slime_ros.ros.node']


def test_every_import_goes_to_the_same_or_a_lower_layer():
    assert upward(GRAPH) == []


@pytest.mark.parametrize('name, source, target', [
    ('slime_ros.topics.messages', 'from ..logs import recording', 'slime_ros.logs.recording'),
    ('slime_ros.logs.run_log', 'def f():\n    from slime_ros.offline.runner import run', 'slime_ros.offline.runner'),
    ('slime_ros.ros.node', 'import slime_ros.batch.cli', 'slime_ros.batch.cli'),
    ('slime_ros.offline.runner', 'from slime_ros.ros import node', 'slime_ros.ros.node'),
    ('solver.bodies', 'from slime_ros.topics.messages import stamp', 'slime_ros.topics.messages'),
])
def test_an_upward_import_is_reported(name, source, target):
    assert upward({name: imported(source, name, GRAPH)}) == [(name, target)]


def test_a_downward_or_sideways_import_is_not():
    source = 'from ..offline import runner\nfrom . import spec\nfrom slime_ros.logs.run_log import RunLog'
    targets = imported(source, 'slime_ros.batch.job', GRAPH)
    assert targets == {'slime_ros.offline.runner', 'slime_ros.batch.spec', 'slime_ros.logs.run_log'}
    assert upward({'slime_ros.batch.job': targets}) == []


def test_the_tests_mirror_the_subpackages():
    """test/slime_ros/<sub>/ for each slime_ros/<sub>/ package, and no folder for one that is not."""
    package = {d for d in os.listdir(os.path.join(ROOT, 'slime_ros'))
               if os.path.isfile(os.path.join(ROOT, 'slime_ros', d, '__init__.py'))}
    here = os.path.join(ROOT, 'test', 'slime_ros')
    tests = {d for d in os.listdir(here) if os.path.isdir(os.path.join(here, d)) and d != '__pycache__'}
    assert package == tests
