"""slime-sim's estimate before it builds: --dry-run prints it and builds nothing, a scene over --max-memory is
refused at once naming the figures (never allocated), a run's summary keeps the estimate beside its peak
RSS, and a set-up stage over a second shows a bar."""
import json
import os
import subprocess
import sys
import time

from slime_ros.offline.progress_bars import Bars

BIN = os.path.dirname(sys.executable)


def fine_default(tmp_path, spacing):
    text = open('config/scenes/default.yaml').read().replace('spacing: 0.01\n', f'spacing: {spacing}\n')
    path = tmp_path / 'fine.yaml'
    path.write_text(text.replace('../meshes/', os.path.abspath('config/meshes') + '/'))
    return str(path)


def slime_sim(*args):
    return subprocess.run([os.path.join(BIN, 'slime-sim'), *args], capture_output=True, text=True, timeout=300)


def test_dry_run_prints_the_estimate_by_part_and_builds_nothing(tmp_path):
    out = slime_sim('config/scenes/default.yaml', '--dry-run', '--out', str(tmp_path / 'out'))
    assert out.returncode == 0, out.stderr
    assert out.stdout.startswith('slime to star: 10,059 particles, about ') and 'ms per step' in out.stdout
    assert 'shape_matching: clusters: table' in out.stdout and 'compiled kernels' in out.stdout
    assert out.stdout.rstrip().endswith('fits: the run would start') and not (tmp_path / 'out').exists()


def test_a_scene_over_the_limit_is_refused_at_once_with_count_estimate_and_a_spacing_that_fits(tmp_path):
    scene = fine_default(tmp_path, 0.0012)  # 5.8 million particles, about 11 GiB: estimated, never built
    began = time.monotonic()
    out = slime_sim(scene, '--max-memory', '4G', '--out', str(tmp_path / 'out'))
    assert out.returncode == 2 and 'Traceback' not in out.stderr, out.stderr
    assert time.monotonic() - began < 20  # the interpreter's start-up, loaded; 0.6 s quiet
    assert '5,832,968 particles at spacing 0.0012 m need about 11.' in out.stderr
    assert 'over the limit of 4.00 GiB; use a spacing of about 0.0017' in out.stderr
    assert not (tmp_path / 'out').exists()
    dry = slime_sim(scene, '--dry-run', '--max-memory', '4G')
    assert dry.returncode == 2 and 'limit of 4.00 GiB' in dry.stderr
    bad = slime_sim(scene, '--max-memory', 'lots')
    assert bad.returncode == 2 and 'is not an amount of memory' in bad.stderr


def test_a_run_keeps_its_estimate_beside_its_peak_memory(tmp_path):
    """The second of two runs: the first may compile a kernel the scene's modules' cache did not hold yet (a
    compile costs LLVM up to 125 MB more, which footprint counts only when a module has no cache at all)."""
    for _ in range(2):
        out = slime_sim('config/scenes/drop.yaml', '--steps', '2', '--no-progress', '--out', str(tmp_path / 'o'))
        assert out.returncode == 0, out.stderr
    assert 'slime-sim: ' in out.stderr and 'particles, about' in out.stderr
    summary = json.loads((tmp_path / 'o' / 'summary.json').read_text())
    estimate = summary['estimate']
    assert estimate['particles'] == summary['particles'] and estimate['particles_exact']
    assert 0.8 < estimate['bytes'] / summary['peak_rss_bytes'] < 1.25


def test_a_stage_is_drawn_once_it_has_taken_a_second_and_a_quick_one_is_not(capsys):
    bars = Bars()
    with bars.stage('quick stage', 3) as advance:
        advance(3)
    with bars.stage('slow stage', 3) as advance:
        time.sleep(1.6)  # one unit that takes long: the ticker draws it meanwhile
        advance(1)
    err = capsys.readouterr().err
    assert 'slow stage' in err and 'quick stage' not in err
    with Bars(enabled=False).stage('hidden', 1) as advance:
        time.sleep(1.2)
        advance(1)
    assert 'hidden' not in capsys.readouterr().err


def test_ctrl_c_during_a_long_set_up_ends_with_one_line(tmp_path):
    """SIGINT while a keyframe is filled for 125k particles: exit 130, no traceback."""
    import signal
    scene = tmp_path / 'long.yaml'
    scene.write_text(f"""spacing: 0.004
bodies: [{{shape: box, center: [0, 0, 0.1], size: [0.2, 0.2, 0.2]}}]
time: {{dt: 0.002}}
effects: {{gravity: {{}}}}
keyframes: [{{id: star, mesh: {os.path.abspath('config/meshes/star.stl')}, time: 5.0, fit_volume: true}}]
control: {{method: direct}}
""")
    proc = subprocess.Popen([os.path.join(BIN, 'slime-sim'), str(scene), '--out', str(tmp_path / 'o')],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    err = ''
    while 'filling its mesh' not in err:  # the bar is drawn once the fill has taken a second
        char = proc.stderr.read(1)
        assert char, f'slime-sim ended before its fill was drawn: {err}'
        err += char
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    assert proc.returncode == 130 and 'slime-sim: interrupted' in rest and 'Traceback' not in err + rest
