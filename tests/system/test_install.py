"""orbatt as a user installs it: a pure-Python wheel and an sdist that
``twine check`` passes, installed into a fresh venv in a temporary folder, the checkout it was
built from deleted, then run from another folder:

* ``orbatt --version``, ``orbatt scenarios``, ``orbatt init``;
* ``orbatt run paper_coupled --set run.orbits=0.3 --out R``: its FMUs built on first use into
  the user's cache (``ORBATT_CACHE``, private), the manifest naming the version and no commit;
* ``orbatt build --out F``, and one FMU of F run in fmusim under ``env -i``;
* a command that needs an extra that is not installed says which, in one line;
* nothing of the user's folder is deleted or replaced.

``long``: it builds, installs (from the package index) and runs (about a minute).
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests" / "interop"))
from native_hosts import require_tool  # noqa: E402

pytestmark = [pytest.mark.system, pytest.mark.long]


def _run(cmd, cwd, env=None, ok=True, timeout=600):
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if ok:
        assert r.returncode == 0, f"{cmd}: exit {r.returncode}\n{r.stdout}\n{r.stderr}"
    return r


def _checkout_copy(dest: Path) -> Path:
    """The checkout's files as git sees them (tracked and new, not ignored), copied to ``dest``."""
    names = subprocess.run(["git", "-C", str(ROOT), "ls-files", "-co", "--exclude-standard", "-z"],
                           capture_output=True, check=True).stdout.decode().split("\0")
    for n in filter(None, names):
        src = ROOT / n
        if src.is_file():
            (dest / n).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / n)
    return dest


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(venv's bin folder, the wheel) of orbatt built from a copy of the checkout, the copy deleted."""
    import importlib.util
    from native_hosts import unavailable
    missing = [m for m in ("build", "twine") if importlib.util.find_spec(m) is None]
    if missing:             # skipped with the reason; under CI (CI=true) a failure
        unavailable(f"{' and '.join(missing)} not installed: pip install -e '.[dev]' -c constraints-test.txt")
    base = tmp_path_factory.mktemp("install")
    src = _checkout_copy(base / "src")
    dist = base / "dist"
    _run([sys.executable, "-m", "build", "--outdir", dist, src], cwd=base)
    shutil.rmtree(src)                            # the checkout is gone: the install must not need it
    wheels, sdists = sorted(dist.glob("*.whl")), sorted(dist.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1, sorted(dist.iterdir())
    _run([sys.executable, "-m", "twine", "check", "--strict", *wheels, *sdists], cwd=base)
    _run([sys.executable, "-m", "venv", base / "venv"], cwd=base)
    bin_ = base / "venv" / "bin"
    _run([bin_ / "python", "-m", "pip", "install", "--quiet", wheels[0]], cwd=base, timeout=900)
    return bin_, wheels[0]


def test_the_wheel_is_pure_python_and_carries_the_shipped_files(installed):
    import master
    _, wheel = installed
    assert wheel.name == f"orbatt-{master.__version__}-py3-none-any.whl"
    names = set(zipfile.ZipFile(wheel).namelist())
    assert not [n for n in names if n.endswith((".so", ".pyd", ".dll", ".dylib", ".pyc"))]
    for n in ("master/scenarios/paper_coupled.toml", "master/campaigns/paper_guidance_mc.toml",
              "master/fmu_sources/KeplerOrbit.py", "master/fmu_sources/native/lifecycle.c",
              "master/fmi/native/exchange.c", "orbatt_core/kepler.py", "orbatt_fmi/slave.py"):
        assert n in names, n
    shipped = {p.name for p in (ROOT / "scenarios").glob("*.toml")}
    assert {n.rsplit("/", 1)[1] for n in names if n.startswith("master/scenarios/")} == shipped


def test_an_installed_orbatt_runs_its_quick_start_from_any_folder(installed, tmp_path):
    import master
    bin_, _ = installed
    work = tmp_path / "work"
    work.mkdir()
    (work / "mine.txt").write_text("a file of the user's")
    env = {"PATH": f"{bin_}:/usr/bin:/bin", "HOME": str(tmp_path / "home"), "ORBATT_CACHE": str(tmp_path / "cache")}
    orbatt = bin_ / "orbatt"
    assert _run([orbatt, "--version"], work, env).stdout.strip() == f"orbatt {master.__version__}"
    names = [ln.split()[0] for ln in _run([orbatt, "scenarios"], work, env).stdout.splitlines()]
    assert names == sorted(p.stem for p in (ROOT / "scenarios").glob("*.toml"))
    _run([orbatt, "init", "paper_coupled", "case.toml"], work, env)
    assert (work / "case.toml").read_bytes() == (ROOT / "scenarios" / "paper_coupled.toml").read_bytes()

    r = _run([orbatt, "run", "paper_coupled", "--set", "run.orbits=0.3", "--out", "R"], work, env)
    assert "built " in r.stderr and str(tmp_path / "cache") in r.stderr
    man = json.loads((work / "R" / "manifest.json").read_text())
    assert man["finished"] and man["versions"]["orbatt"] == master.__version__
    assert "orbatt_git_commit" not in man["versions"]                # an installed orbatt has none
    assert (work / "R" / "results.csv").stat().st_size > 1000 and (work / "R" / "summary.png").is_file()
    fmus = tmp_path / "cache" / "fmus"
    assert oct((tmp_path / "cache").stat().st_mode & 0o777) == "0o700"
    ran = {Path(f["path"]) for f in man["fmus"].values()}
    assert len(ran) >= 4 and all(p.parent.parent == fmus for p in ran), ran

    r = _run([orbatt, "build", "--out", "F"], work, env)
    assert len(list((work / "F").glob("*.fmu"))) == 10, r.stdout
    fmusim = require_tool("fmusim")
    out = tmp_path / "kepler.csv"
    _run(["env", "-i", fmusim, "--interface-type", "cs", "--stop-time", "100", "--output-interval", "10",
          "--output-file", out, work / "F" / "KeplerOrbit.fmu"], work)
    rows = out.read_text().splitlines()
    assert rows[0].startswith('"time","r[1]"') and len(rows) == 12, rows[:3]

    r = _run([orbatt, "sweep", "paper_guidance_mc", "--out", "S"], work, env, ok=False)
    assert r.returncode == 1 and r.stderr.strip().count("\n") == 0, r.stderr
    assert "needs distributed, which is not installed: pip install 'orbatt[sweep]'" in r.stderr
    assert (work / "mine.txt").read_text() == "a file of the user's"
    assert sorted(p.name for p in work.iterdir()) == ["F", "R", "case.toml", "mine.txt"]
