"""benchmarks/run.py still runs end to end (tiny sizes; the speed numbers are not checked)."""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_benchmark_report_runs_and_reports_every_rate():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "run.py"), "--smoke", "--json"],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr[-2000:]
    d = json.loads(out.stdout)
    for key in ("ur5_steps_per_s", "linear_motor_steps_per_s", "ur5_realtime_factor",
                "sweep_env_steps_per_s", "sweep_process_executor_env_steps_per_s"):
        assert d[key] > 0, key
