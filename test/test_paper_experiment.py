"""scripts/paper_experiment.py runs end to end and writes what the README shows."""
import csv
import subprocess
import sys


def test_quick_experiment_writes_csv_and_figures(tmp_path):
    out = subprocess.run([sys.executable, 'scripts/paper_experiment.py', '--quick', '--out', str(tmp_path)],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    summary = list(csv.DictReader(open(tmp_path / 'summary.csv')))
    methods = [row['method'] for row in summary]
    assert methods == ['none', 'direct', 'blend 0.1', 'blend 0.3', 'blend 0.5', 'blend 0.7', 'reference',
                       'direct k 0.5', 'blend 0.7 k 0.5']
    rms = {row['method']: float(row['rms_spacings']) for row in summary}
    assert rms['reference'] < 0.25 * rms['none']  # the controls do follow the keyframe
    rows = list(csv.DictReader(open(tmp_path / 'rms.csv')))
    assert len(rows) == 9 * 30  # 0.5 s at 1/60 s
    for name in ('fig3_rms.png', 'fig4_snapshots.png'):
        assert (tmp_path / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
