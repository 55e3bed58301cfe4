"""The C-host tests say why they skip, in pytest's own summary.

In a clone that is not next to ``../shared`` (no ``tools/c-hosts``) the C-host tests skip; with
pytest's default ``-rfE`` that was a row of bare ``s``. ``addopts = "-rfEs"`` (pyproject.toml)
lists each skip reason, folded by reason, in the short test summary.
"""
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

pytestmark = pytest.mark.interop

ROOT = Path(__file__).resolve().parents[2]


def test_pytest_reports_skip_reasons_by_default():
    with open(ROOT / "pyproject.toml", "rb") as f:
        opts = tomllib.load(f)["tool"]["pytest"]["ini_options"]["addopts"].split()
    chars = [o[2:] for o in opts if o.startswith("-r")]
    assert chars and all(c in chars[-1] for c in "fEs"), opts     # skips, and failures and errors still


def test_c_host_tests_print_why_they_skip(tmp_path):
    """With no C hosts (an empty $ORBATT_C_HOSTS, not under CI) the summary names the missing tool,
    the folder looked in and the variable to set."""
    empty = tmp_path / "no-c-hosts"
    empty.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in ("CI", "PYTEST_ADDOPTS", "PYTEST_XDIST_WORKER")}
    env["ORBATT_C_HOSTS"] = str(empty)
    res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                          "tests/interop/test_c_hosts.py", "-k",
                          "test_fmusim_matches_fmpy or test_compliance_checker_matches_fmpy"],
                         cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    summary = res.stdout.split("short test summary info", 1)[1]
    skipped = re.findall(r"^SKIPPED \[(\d+)\] (\S+): (.*)$", summary, re.M)
    assert {reason for _, _, reason in skipped} == {
        f"{tool} not found in {empty} (set ORBATT_C_HOSTS to the folder of the C hosts)"
        for tool in ("fmusim", "fmuCheck.linux64")}, summary
    n = sum(int(k) for k, _, _ in skipped)
    assert re.search(rf"\b{n} skipped\b", res.stdout) and n >= 2, res.stdout[-500:]
