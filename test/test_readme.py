"""The README and docs/ keep their promises: two commands first, a README of two screens whose quick-start
lines run, every link and image resolving, every scene key documented."""
import glob
import os
import re
import shlex
import subprocess
import sys

import pytest

README = open('README.md', encoding='utf-8').read()
PAGES = ['README.md', 'CHANGELOG.md', *sorted(glob.glob('docs/*.md'))]
SCENES_PAGE = open('docs/scenes.md', encoding='utf-8').read()
LINK = re.compile(r'!?\[[^\]]*\]\(([^)\s]+)\)')


def test_readme_opens_with_exactly_the_two_commands():
    first = [line.strip() for line in README.splitlines()[:3] if line.strip()]
    assert [line.split('#')[0].strip() for line in first] == ['make run', 'make test']


def test_readme_is_two_screens_and_links_every_docs_page():
    assert len(README.splitlines()) <= 200
    linked = {target.split('#')[0] for target in LINK.findall(README)}
    assert set(glob.glob('docs/*.md')) <= linked, 'a docs page the README does not link'


def slug(heading):
    """The anchor GitHub gives a Markdown heading."""
    text = re.sub(r'[^\w\- ]', '', heading.strip().lower())
    return text.replace(' ', '-')


def anchors(path):
    with open(path, encoding='utf-8') as f:
        return {slug(line.lstrip('#')) for line in f if line.startswith('#')}


def test_slugs_are_githubs():
    assert slug(' The integrators (`time.integrator`)') == 'the-integrators-timeintegrator'
    assert slug(" The paper's experiment") == 'the-papers-experiment'
    assert slug(' Real time (`bench/bench_realtime.py`)') == 'real-time-benchbench_realtimepy'


def broken(page):
    """The relative links and images of a page whose file, or whose heading, does not exist."""
    with open(page, encoding='utf-8') as f:
        targets = LINK.findall(f.read())
    out = []
    for target in targets:
        if re.match(r'[a-z]+://', target):
            continue
        path, _, anchor = target.partition('#')
        resolved = os.path.normpath(os.path.join(os.path.dirname(page), path)) if path else page
        if not os.path.exists(resolved) or anchor and not (resolved.endswith('.md') and anchor in anchors(resolved)):
            out.append(target)
    return out


@pytest.mark.parametrize('page', PAGES)
def test_every_relative_link_and_image_resolves(page):
    assert broken(page) == []


def test_a_broken_link_or_anchor_is_caught(tmp_path):
    (tmp_path / 'other.md').write_text('# Other page\n')
    page = tmp_path / 'page.md'
    page.write_text('# Title\n\n[gone](missing.md) [here](#title) [not](#nowhere) [there](other.md#other-page) '
                    '![img](other.md#gone)\n')
    assert broken(str(page)) == ['missing.md', '#nowhere', 'other.md#gone']


def quick_start():
    """The commands of the README's *Use it* block, one per line, comments removed."""
    block = README.split('## Use it', 1)[1].split('```', 2)[1]
    return [line.split('  #')[0].strip() for line in block.splitlines() if line.strip()]


@pytest.mark.parametrize('command', quick_start())
def test_each_quick_start_command_runs(command):
    """The solver's one-liner runs as written; every other command (a node, a client, long runs) answers
    --help."""
    words = shlex.split(command)
    assert os.path.exists(words[0]), f'{words[0]} is not installed by make'
    if words[1:2] == ['-c']:
        out = subprocess.run(words, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0 and float(out.stdout.strip()) > 0.0, out.stderr
        return
    out = subprocess.run([words[0], '--help'], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0 and 'usage' in out.stdout.lower(), out.stdout + out.stderr


def test_scene_key_reference_is_the_generated_one():
    out = subprocess.run([sys.executable, 'scripts/scene_keys.py'], capture_output=True, text=True, check=True)
    block = SCENES_PAGE.split('<!-- SCENE-KEYS:BEGIN (scripts/scene_keys.py --write) -->')[1]
    assert block.split('<!-- SCENE-KEYS:END -->')[0].strip() == out.stdout.strip(), 'run scripts/scene_keys.py --write'


def test_every_key_used_by_a_shipped_scene_is_documented():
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

    def documented_as(key):
        """A key by the name the reference gives it: a material's materials.<name>.K (its effect blocks' keys
        effects.E.K), a spawned body's bodies[].K."""
        if key.startswith('spawns[].body.'):
            return 'bodies[].' + key[len('spawns[].body.'):]
        parts = key.split('.')
        if parts[0] != 'materials' or len(parts) == 1:
            return key
        if len(parts) == 2:
            return 'materials'
        if len(parts) >= 4:
            return '.'.join(['effects', *parts[2:]])
        return '.'.join(['materials', '<name>', *parts[2:]])

    documented = set(re.findall(r'\| `([^`]+)` \|', SCENES_PAGE))
    for path in glob.glob('config/scenes/*.yaml'):
        data = yaml.safe_load(open(path))
        for key in map(documented_as, keys(data, '')):
            if key.startswith('effects.') and key.count('.') == 1:
                continue  # the effect names themselves
            assert key in documented, f'{path}: {key} is not in docs/scenes.md'
