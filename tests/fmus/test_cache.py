"""fmus tier: where FMUs are built and what is trusted there.

An installed orbatt builds its FMUs into the user's cache (``ORBATT_CACHE``): folders made
private and checked, each FMU's SHA-256 recorded in its stamp when built and checked
before every use. A changed FMU in orbatt's own folders is built again with a warning; in a
folder of the user's (``orbatt build --out``) it is never replaced without ``--force``.
"""
import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from master.campaign.sweep import fmu_problems
from master.errors import BuildError
from master.fmi import build as build_mod
from master.fmi import cache

pytestmark = pytest.mark.fmus

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def built_once(tmp_path_factory, fmu_paths):
    """A folder with KeplerOrbit.fmu as orbatt build left it (a copy of the session's, stamp included)."""
    def make():
        d = tmp_path_factory.mktemp("fmus")
        src = fmu_paths["KeplerOrbit"]
        shutil.copy2(src, d / src.name)
        shutil.copy2(src.with_name(src.name + ".sha256"), d / (src.name + ".sha256"))
        return d
    return make


def test_a_stamp_records_the_sources_and_the_fmu_file(fmu_paths):
    fmu = fmu_paths["KeplerOrbit"]
    rec = build_mod.read_stamp(fmu.with_name(fmu.name + ".sha256"))
    assert rec == (build_mod.source_hash("KeplerOrbit"), cache.file_sha256(fmu))
    assert build_mod.built_state("KeplerOrbit", fmu.parent) is None


def test_an_fmu_changed_after_its_build_is_built_again_with_a_warning(built_once):
    d = built_once()
    fmu = d / "KeplerOrbit.fmu"
    with zipfile.ZipFile(fmu, "a") as z:        # still a valid archive: only its SHA-256 tells
        z.writestr("resources/extra.py", "print('not ours')\n")
    assert build_mod.built_state("KeplerOrbit", d) == "changed since orbatt built it"
    warned = []
    path, built = build_mod.build_fmu("KeplerOrbit", dest=d, warn=warned.append)
    assert built and len(warned) == 1 and "changed since orbatt built it" in warned[0] and str(fmu) in warned[0]
    assert "resources/extra.py" not in zipfile.ZipFile(path).namelist()
    assert build_mod.built_state("KeplerOrbit", d) is None


def test_an_fmu_without_orbatts_stamp_is_built_again_in_orbatts_folders(built_once):
    d = built_once()
    (d / "KeplerOrbit.fmu.sha256").write_text("not a stamp\n")
    assert build_mod.built_state("KeplerOrbit", d) == "not written by orbatt build"
    warned = []
    _, built = build_mod.build_fmu("KeplerOrbit", dest=d, warn=warned.append)
    assert built and len(warned) == 1 and "has no stamp of orbatt build" in warned[0]


def test_an_fmu_of_an_older_orbatt_is_built_again(built_once):
    """0.1.0's stamp held the sources' SHA-256 only: its FMUs are rebuilt, silently in orbatt's
    folders, with a note in a user's (they are orbatt's files either way)."""
    for replace_changed, notes in ((True, 0), (False, 1)):
        d = built_once()
        (d / "KeplerOrbit.fmu.sha256").write_text(build_mod.source_hash("KeplerOrbit") + "\n")
        assert build_mod.built_state("KeplerOrbit", d) == "built by an older orbatt"
        warned = []
        _, built = build_mod.build_fmu("KeplerOrbit", dest=d, warn=warned.append, replace_changed=replace_changed)
        assert built and len(warned) == notes and build_mod.built_state("KeplerOrbit", d) is None
        assert all("built by an older orbatt; building it again" in w for w in warned)


@pytest.mark.parametrize("link", ["fmu", "stamp", "dangling fmu"])
def test_a_link_in_a_users_folder_is_refused_and_never_written_through(built_once, tmp_path, link):
    d = built_once()
    precious = tmp_path / "precious.bin"
    precious.write_bytes(b"precious")
    name = d / ("KeplerOrbit.fmu.sha256" if link == "stamp" else "KeplerOrbit.fmu")
    name.unlink()
    if link == "dangling fmu":
        name.symlink_to(tmp_path / "elsewhere.fmu")
    else:
        name.symlink_to(precious)
    with pytest.raises(BuildError, match=r"KeplerOrbit\.fmu: is a symbolic link; not replaced"):
        build_mod.build_fmu("KeplerOrbit", dest=d, replace_changed=False)
    _, built = build_mod.build_fmu("KeplerOrbit", dest=d, replace_changed=False, force=True)
    assert built and not name.is_symlink() and build_mod.built_state("KeplerOrbit", d) is None
    assert precious.read_bytes() == b"precious" and not (tmp_path / "elsewhere.fmu").exists()


def test_a_foreign_stamp_in_a_users_folder_is_not_replaced(tmp_path):
    """A ``KeplerOrbit.fmu.sha256`` of the user's (a sha256sum file, say) beside no FMU stays."""
    (tmp_path / "KeplerOrbit.fmu.sha256").write_text("mine\n")
    with pytest.raises(BuildError, match=r"KeplerOrbit\.fmu: does not exist, but KeplerOrbit\.fmu\.sha256 does "
                                         r"and orbatt did not write it; not replaced"):
        build_mod.build_fmu("KeplerOrbit", dest=tmp_path, replace_changed=False)
    assert (tmp_path / "KeplerOrbit.fmu.sha256").read_text() == "mine\n"


def test_concurrent_first_builds_into_one_folder_all_succeed(tmp_path):
    """Three processes building the same FMU into one new folder (three `orbatt run`s started
    together on a fresh install): each succeeds, the FMU is whole and its stamp matches it, and
    no temporary file is left."""
    code = ("import sys; from master.fmi.build import build_fmu; "
            "build_fmu('ThrustGate', dest=sys.argv[1], warn=lambda m: print('WARN', m))")
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_sources'}"}
    procs = [subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(3)]
    results = [p.communicate(timeout=300) + (p.returncode,) for p in procs]
    assert all(rc == 0 and "WARN" not in out for out, err, rc in results), results
    assert build_mod.built_state("ThrustGate", tmp_path) is None
    zipfile.ZipFile(tmp_path / "ThrustGate.fmu").testzip()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ThrustGate.fmu", "ThrustGate.fmu.sha256"]


def test_a_users_fmu_dir_is_not_rebuilt_over_by_a_run(tmp_path, monkeypatch):
    """ORBATT_FMU_DIR names a folder of the user's: an FMU there that orbatt did not write stops
    the run with one line saying how to replace it, and stays as it was."""
    from master.fmi.resolve import resolve_fmu
    (tmp_path / "ThrustGate.fmu").write_bytes(b"my experimental gate")
    monkeypatch.setenv("ORBATT_FMU_DIR", str(tmp_path))
    with pytest.raises(BuildError, match=r"ThrustGate\.fmu: has no stamp of orbatt build; not replaced "
                                         r"\(remove it, or run `orbatt build --force ThrustGate` to replace it\)"):
        resolve_fmu("ThrustGate")
    assert (tmp_path / "ThrustGate.fmu").read_bytes() == b"my experimental gate"
    from master.errors import OrbattError
    assert issubclass(BuildError, OrbattError)          # the CLI's one line, exit 1


def test_in_a_users_folder_a_changed_fmu_is_refused_until_forced(built_once):
    d = built_once()
    fmu = d / "KeplerOrbit.fmu"
    fmu.write_bytes(fmu.read_bytes() + b"theirs")
    mine = fmu.read_bytes()
    with pytest.raises(BuildError, match=r"KeplerOrbit\.fmu: changed since orbatt built it .*not replaced "
                                         r"\(remove it, or pass --force"):
        build_mod.build_fmu("KeplerOrbit", dest=d, replace_changed=False)
    assert fmu.read_bytes() == mine                      # untouched
    _, built = build_mod.build_fmu("KeplerOrbit", dest=d, replace_changed=False, force=True)
    assert built and build_mod.built_state("KeplerOrbit", d) is None


def test_a_campaign_worker_sees_a_changed_fmu_as_a_problem(built_once, monkeypatch):
    d = built_once()
    monkeypatch.setenv("ORBATT_FMU_DIR", str(d))
    assert fmu_problems(["KeplerOrbit"]) == []
    fmu = d / "KeplerOrbit.fmu"
    fmu.write_bytes(fmu.read_bytes() + b"x")
    assert fmu_problems(["KeplerOrbit"]) == [f"{fmu} changed since orbatt built it"]
    fmu.unlink()
    assert fmu_problems(["KeplerOrbit"]) == [f"{fmu} missing"]


# ---------------------------------------------------------------- the cache folder
@pytest.fixture
def cache_env(monkeypatch, tmp_path):
    monkeypatch.delenv("ORBATT_CACHE_DIR", raising=False)
    monkeypatch.setenv("ORBATT_CACHE", str(tmp_path / "c"))
    return tmp_path / "c"


def test_the_cache_is_made_private_and_keyed(cache_env):
    import master
    folder = cache.fmu_cache_dir("0123abcd")
    assert folder == cache_env / "fmus" / f"{cache.fmu_cache_key()}-0123abcd"
    assert cache.fmu_cache_key().startswith(f"{master.__version__}-")
    assert f"py{sys.version_info[0]}.{sys.version_info[1]}" in cache.fmu_cache_key()
    for level in (cache_env, cache_env / "fmus", folder):
        assert stat.S_IMODE(level.stat().st_mode) == 0o700, level


def test_the_cache_variable_wins_and_the_old_name_still_works(monkeypatch, tmp_path):
    monkeypatch.setenv("ORBATT_CACHE_DIR", str(tmp_path / "old"))
    monkeypatch.delenv("ORBATT_CACHE", raising=False)
    assert cache.cache_dir() == tmp_path / "old"
    monkeypatch.setenv("ORBATT_CACHE", str(tmp_path / "new"))
    assert cache.cache_dir() == tmp_path / "new"
    monkeypatch.delenv("ORBATT_CACHE", raising=False)
    monkeypatch.delenv("ORBATT_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.cache_dir() == tmp_path / "xdg" / "orbatt"


@pytest.mark.parametrize("how", ["group-writable", "world-writable", "symlink"])
def test_a_cache_others_can_change_runs_no_fmu(cache_env, tmp_path, how):
    folder = cache_env / "fmus" / cache.fmu_cache_key()
    if how == "symlink":
        real = tmp_path / "elsewhere"
        real.mkdir(mode=0o700)
        (cache_env / "fmus").mkdir(mode=0o700, parents=True)
        folder.symlink_to(real)
        match = "symbolic link"
    else:
        folder.mkdir(mode=0o700, parents=True)
        os.chmod(folder, 0o770 if how == "group-writable" else 0o707)
        match = "writable by group or others"
    with pytest.raises(BuildError, match=f"{match}.*orbatt runs no FMU from it"):
        cache.fmu_cache_dir()


def test_a_shared_sticky_cache_says_to_use_a_folder_of_ones_own(tmp_path, monkeypatch):
    """ORBATT_CACHE=/tmp (sticky, world-writable): refused, and the line says what to set instead of
    suggesting a chmod of a shared folder."""
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o1777)
    monkeypatch.delenv("ORBATT_CACHE_DIR", raising=False)
    monkeypatch.setenv("ORBATT_CACHE", str(shared))
    with pytest.raises(BuildError, match=f"{shared} is a shared folder, writable by others \\(set ORBATT_CACHE "
                                         f"to a folder of your own, e.g. {shared}/orbatt-"):
        cache.fmu_cache_dir()
    assert list(shared.iterdir()) == []


@pytest.mark.skipif(not hasattr(os, "getuid") or os.getuid() != 0, reason="needs root to give a folder away")
def test_a_cache_of_another_user_runs_no_fmu(cache_env):
    cache_env.mkdir(mode=0o700)
    os.chown(cache_env, 65534, 65534)
    with pytest.raises(BuildError, match="belongs to another user.*orbatt runs no FMU from it"):
        cache.fmu_cache_dir()


def test_an_installed_orbatt_builds_into_the_cache(monkeypatch, cache_env):
    """Without a checkout (an installed orbatt) and without ORBATT_FMU_DIR, fmu_dir() is the cache."""
    monkeypatch.delenv("ORBATT_FMU_DIR", raising=False)
    monkeypatch.setattr(build_mod, "FMU_DIR", None)
    assert build_mod.fmu_dir() == cache_env / "fmus" / f"{cache.fmu_cache_key()}-{build_mod.sources_digest()}"
    monkeypatch.setenv("ORBATT_FMU_DIR", str(cache_env / "mine"))
    assert build_mod.fmu_dir() == cache_env / "mine"


# ---------------------------------------------------------------- the command line
def _orbatt(*args, cwd, env=None):
    return subprocess.run([sys.executable, "-m", "master.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300,
                          env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_sources'}", **(env or {})})


def test_build_out_writes_fmus_and_stamps_and_leaves_other_files(tmp_path):
    out = tmp_path / "my fmus"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "ThrustGate.fmu").write_bytes(b"my own ThrustGate")
    r = _orbatt("build", "--out", out, "KeplerOrbit", "ThrustGate", cwd=tmp_path)
    assert r.returncode == 1, r.stdout + r.stderr
    assert r.stderr.count("\n") == 1 and "ThrustGate.fmu: has no stamp of orbatt build; not replaced" in r.stderr
    assert (out / "ThrustGate.fmu").read_bytes() == b"my own ThrustGate"
    assert build_mod.built_state("KeplerOrbit", out) is None           # built before the refusal
    r = _orbatt("build", "--out", out, "KeplerOrbit", cwd=tmp_path)
    assert r.returncode == 0 and f"up to date: {out / 'KeplerOrbit.fmu'}" in r.stdout, r.stderr
    assert sorted(p.name for p in out.iterdir()) == ["KeplerOrbit.fmu", "KeplerOrbit.fmu.sha256",
                                                     "ThrustGate.fmu", "notes.txt"]
    r = _orbatt("build", "--out", out, "NoSuchModel", cwd=tmp_path)
    assert r.returncode == 1 and "no model NoSuchModel (models: KeplerOrbit," in r.stderr


def test_scenarios_lists_each_shipped_scenario_with_its_description(tmp_path):
    from master.config.locate import known_campaigns, known_scenarios, scenario_dir
    from master.config.scenario import tomllib
    r = _orbatt("scenarios", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert [ln.split()[0] for ln in lines] == known_scenarios() and len(lines) >= 10
    for ln in lines:
        name, desc = ln.split(None, 1)
        assert desc == tomllib.loads((scenario_dir() / f"{name}.toml").read_text())["description"]
    r = _orbatt("scenarios", "--campaigns", cwd=tmp_path)
    assert [ln.split()[0] for ln in r.stdout.splitlines()] == known_campaigns() and known_campaigns()


def test_init_copies_a_shipped_file_and_never_overwrites(tmp_path):
    from master.config.locate import campaign_dir, scenario_dir
    r = _orbatt("init", "paper_coupled", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "paper_coupled.toml").read_bytes() == (scenario_dir() / "paper_coupled.toml").read_bytes()
    (tmp_path / "sub").mkdir()
    assert _orbatt("init", "paper_guidance_mc", "sub", cwd=tmp_path).returncode == 0
    assert (tmp_path / "sub" / "paper_guidance_mc.toml").read_bytes() == \
        (campaign_dir() / "paper_guidance_mc.toml").read_bytes()
    (tmp_path / "mine.toml").write_text("mine")
    r = _orbatt("init", "paper_coupled", "mine.toml", cwd=tmp_path)
    assert r.returncode == 1 and "mine.toml exists; it is never overwritten" in r.stderr
    assert (tmp_path / "mine.toml").read_text() == "mine"
    r = _orbatt("init", "paper_cupled", cwd=tmp_path)
    assert r.returncode == 1 and "not a shipped scenario or campaign (scenarios: formation_maneuver" in r.stderr


def test_version_is_the_one_version(tmp_path):
    import master
    r = _orbatt("--version", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip() == f"orbatt {master.__version__}"
    from importlib import metadata

    import orbatt_core
    assert metadata.version("orbatt") == master.__version__ == orbatt_core.__version__   # the FMUs' version too


def test_a_run_from_a_git_checkout_records_its_commit():
    """The manifest's versions: orbatt's version always; the commit only where there is one (the
    installed case: tests/system/test_install.py)."""
    import master
    from master.output.results import package_versions
    v = package_versions()
    assert v["orbatt"] == master.__version__
    git = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    if git.returncode != 0:
        pytest.skip(f"no git checkout here (git rev-parse HEAD: {git.stderr.strip()})")
    assert v["orbatt_git_commit"] == git.stdout.strip() and isinstance(v["orbatt_git_dirty"], bool)


@pytest.mark.parametrize("tree, expected", [
    ("checkout", True), ("no pyproject", False), ("another project", False), ("no fmu_sources", False),
    ("single quotes", True)])
def test_a_checkout_is_told_from_an_installation(tmp_path, tree, expected):
    """checkout(): the folder above ``master`` is orbatt's source tree only when it has
    fmu_sources/orbatt_core and a pyproject.toml whose [project] name is orbatt (read as TOML);
    a site-packages folder, or another project's folder holding a copied master, is not."""
    root = tmp_path / "root"
    shutil.copytree(ROOT / "master", root / "master", ignore=shutil.ignore_patterns("__pycache__"))
    if tree != "no fmu_sources":
        (root / "fmu_sources" / "orbatt_core").mkdir(parents=True)
    name = {"another project": '"other"', "single quotes": "'orbatt'"}.get(tree, '"orbatt"')
    if tree != "no pyproject":
        (root / "pyproject.toml").write_text(f"[project]\nname = {name}\n")
    r = subprocess.run([sys.executable, "-c", "from master.config.locate import checkout; print(checkout())"],
                       cwd=root, capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": str(root)})
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == (str(root) if expected else "None")


def test_importing_master_loads_no_core():
    """master.__version__ is read from orbatt_core/__init__.py, not imported: an FMU loaded into the
    process later must import the core shipped in its own resources (test_fmu_lifecycle.py)."""
    r = subprocess.run([sys.executable, "-c", "import sys, master; print(master.__version__, 'orbatt_core' in sys.modules)"],
                       capture_output=True, text=True, timeout=60,
                       env={**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'fmu_sources'}"})
    import orbatt_core
    assert r.returncode == 0 and r.stdout.split() == [orbatt_core.__version__, "False"], r.stdout + r.stderr
