"""Damaged or odd files and arguments orbatt reads: one clear line, non-zero exit."""
import json

import pytest

from fault_fmus import ROOT, one_error_line, orbatt

# one xdist worker runs the module (--dist loadgroup): its module-scoped fixture is made once
pytestmark = [pytest.mark.faults, pytest.mark.xdist_group("damaged_inputs")]


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    r = orbatt("run", "paper_guidance_only", "--set", "run.orbits=0.2", "--no-plot", "--out", out)
    assert r.returncode == 0, r.stderr
    return out


def _damaged(run_folder, tmp_path, name, data):
    for p in run_folder.iterdir():
        (tmp_path / p.name).write_bytes(p.read_bytes())
    (tmp_path / name).write_bytes(data)
    return tmp_path


@pytest.mark.parametrize("name, damage, fragment", [
    ("results.csv", lambda b: b"", "is empty"),
    ("results.csv", lambda b: b[:len(b) // 2 + 7].rstrip(b"\n") + b"", "truncated"),
    ("results.csv", lambda b: b.split(b"\n", 1)[0] + b"\n", "no rows"),
    ("results.csv", lambda b: b"\xff\xfe" + b, "not UTF-8"),
    ("results.csv", lambda b: b.replace(b"\n", b",1\n", 3)[:-1] + b"\n", "fields"),
    ("events.csv", lambda b: b[:-3], "truncated"),
    ("manifest.json", lambda b: b[:len(b) // 2], "not a JSON object"),
    ("manifest.json", lambda b: b"[1, 2]", "not a JSON object"),
])
def test_plot_on_a_damaged_file_is_one_line(run_folder, tmp_path, name, damage, fragment):
    d = _damaged(run_folder, tmp_path, name, damage((run_folder / name).read_bytes()))
    r = orbatt("plot", d)
    (line,) = one_error_line(r)
    assert r.returncode == 1 and name in line and fragment in line, line
    assert not list(d.glob("*.png"))


def test_a_non_utf8_runs_csv_in_a_campaign_folder_is_one_line(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "campaign.json").write_text(json.dumps({"campaign": {}}))    # an earlier orbatt campaign
    (out / "runs.csv").write_bytes(b"index,status\n\xff\xfe\x00garbage\n")
    r = orbatt("sweep", ROOT / "campaigns" / "paper_guidance_mc.toml", "--out", out, "--no-progress",
               "--no-plot", "--workers", "1")
    (line,) = one_error_line(r)
    assert r.returncode == 1 and "runs.csv" in line and "UTF-8" in line


@pytest.mark.parametrize("args, fragment", [
    (("--fmu", "chaser="), "both parts"),
    (("--fmu", "=x.fmu"), "both parts"),
    (("--fmu", f"chaser={ROOT / 'fmus' / 'KeplerOrbit.fmu'}", "--fmu", "chaser=other.fmu"), "given twice"),
])
def test_odd_fmu_arguments_are_refused(tmp_path, args, fragment):
    r = orbatt("run", "paper_guidance_only", *args, "--out", tmp_path / "out")
    (line,) = one_error_line(r)
    assert r.returncode == 1 and fragment in line and "--fmu" in line
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["0", "-1", "soon"])
def test_a_bad_fmi_timeout_is_a_usage_error(tmp_path, value):
    r = orbatt("run", "paper_guidance_only", "--fmi-timeout", value, "--out", tmp_path)
    assert r.returncode == 2 and "--fmi-timeout" in r.stderr and "Traceback" not in r.stderr


def test_a_bad_fmi_call_timeout_in_the_scenario_is_named(tmp_path):
    r = orbatt("run", "paper_guidance_only", "--set", "run.fmi_call_timeout_s=0", "--out", tmp_path)
    assert r.returncode == 1 and "run.fmi_call_timeout_s" in one_error_line(r)[0]
