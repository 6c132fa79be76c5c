"""The README keeps its promises: two commands first, every scene key documented."""
import re
import subprocess
import sys

README = open('README.md', encoding='utf-8').read()


def test_readme_opens_with_exactly_the_two_commands():
    first = [line.strip() for line in README.splitlines()[:3] if line.strip()]
    assert [line.split('#')[0].strip() for line in first] == ['make run', 'make test']


def test_scene_key_reference_is_the_generated_one():
    out = subprocess.run([sys.executable, 'scripts/scene_keys.py'], capture_output=True, text=True, check=True)
    block = README.split('<!-- SCENE-KEYS:BEGIN (scripts/scene_keys.py --write) -->')[1].split('<!-- SCENE-KEYS:END -->')[0]
    assert block.strip() == out.stdout.strip(), 'run scripts/scene_keys.py --write'


def test_every_key_used_by_a_shipped_scene_is_documented():
    import glob

    import yaml

    def keys(node, prefix):
        if isinstance(node, dict):
            for k, v in node.items():
                path = f'{prefix}{k}'
                yield path
                if k not in ('center', 'velocity', 'g', 'min', 'max', 'size'):
                    yield from keys(v, path + '.')
        elif isinstance(node, list):
            for item in node:
                yield from keys(item, prefix[:-1] + '[].')

    documented = set(re.findall(r'\| `([^`]+)` \|', README))
    for path in glob.glob('config/scenes/*.yaml'):
        data = yaml.safe_load(open(path))
        for key in keys(data, ''):
            if key.startswith('effects.') and key.count('.') == 1:
                continue  # the effect names themselves
            assert key in documented, f'{path}: {key} is not in the README'
