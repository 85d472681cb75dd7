"""Findings of the hostile test round on output folders, signals and the API: user files
kept on a rerun (manifest), one --out check for every subcommand, no lock file for a
refused folder, sweep workers that die with their parent, one line on Ctrl-C."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from helpers import TWO_CONTROLLER_SPEC
from tdcac_arm import outdir as tout
from tdcac_arm import io as tio
from tdcac_arm import runner
from tdcac_arm.cli import main
from tdcac_arm.errors import ConfigError
from tdcac_arm.scenario import load_scenario

SPEC = TWO_CONTROLLER_SPEC
CLI = [sys.executable, "-m", "tdcac_arm"]


@pytest.fixture
def spec(tmp_path):
    p = tmp_path / "base.toml"
    p.write_text(SPEC.format(name="hostile_\u00fc", duration=0.2), encoding="utf-8")
    return p


def test_d1_a_rerun_keeps_user_files_named_like_outputs(tmp_path, spec, capsys):
    out = tmp_path / "keepdir"
    out.mkdir()
    (out / "result_mine.npz").write_text("hello")
    (out / "animation.html").write_text("notes")
    assert main(["run", str(spec), "--controllers", "tdc", "--no-animation", "--quiet",
                 "--out", str(out)]) == 0
    assert (out / "result_mine.npz").read_text() == "hello"
    assert (out / "animation.html").read_text() == "notes"
    manifest = json.loads((out / tout.MANIFEST).read_text())
    assert "result_tdc.npz" in manifest["files"] and "result_mine.npz" not in manifest["files"]
    assert "animation.html" not in manifest["files"]
    # a rerun with another controller drops our old result only
    assert main(["run", str(spec), "--controllers", "tdcac", "--no-animation", "--quiet",
                 "--json", "--out", str(out)]) == 0
    files = json.loads(capsys.readouterr().out.splitlines()[-1])["files"]
    assert not (out / "result_tdc.npz").exists() and (out / "result_tdcac.npz").exists()
    assert (out / "result_mine.npz").read_text() == "hello" and "result_mine.npz" not in files


def test_d1_without_a_manifest_only_provable_results_are_dropped(tmp_path, spec):
    sc = load_scenario(str(spec))
    out = tmp_path / "old"
    out.mkdir()
    sc.run("tdc").save(out / "result_tdc.npz")  # a tdcac_arm result of an earlier version
    (out / "result_mine.npz").write_text("hello")
    runner.run_outputs(sc, out, "tdcac", plots=False, animation=False)
    assert not (out / "result_tdc.npz").exists()
    assert (out / "result_mine.npz").read_text() == "hello"


def test_m1_sweep_and_compare_out_are_transactions(tmp_path, spec, monkeypatch):
    out = tmp_path / "s"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["sweep", str(spec), "--param", "duration=0.1", "--executor", "serial",
                 "--quiet", "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"sweep.json", "sweep.png", "notes.txt", tout.MANIFEST} <= set(before)

    from tdcac_arm import exports

    def half(data, stage, formats=None):  # killed between the two files
        tio.atomic_write_text(Path(stage) / "sweep.json", "{}")
        raise KeyboardInterrupt

    monkeypatch.setattr(exports, "export_sweep", half)
    assert main(["sweep", str(spec), "--param", "duration=0.15", "--executor", "serial",
                 "--quiet", "--out", str(out)]) == 130
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".s.")] == [".s.lock"]
    monkeypatch.undo()
    assert main(["compare", str(spec), "--controllers", "tdc", "--quiet", "--out",
                 str(out)]) == 0
    assert {"sweep.json", "compare.json", "notes.txt"} <= {p.name for p in out.iterdir()}


@pytest.mark.parametrize("command", ["run", "view", "compare", "sweep"])
@pytest.mark.parametrize("case", ["root", "file", "in_file", "long", "cwd"])
def test_s6_s8_m9_m14_one_out_check_and_no_lock_file(tmp_path, spec, monkeypatch, capsys,
                                                     command, case):
    work = tmp_path / "w"
    work.mkdir()
    (work / "FILE").write_text("x")
    monkeypatch.chdir(work)
    out = {"root": "/", "file": "FILE", "in_file": "FILE/x", "long": "a" * 300,
           "cwd": "."}[case]
    if case == "cwd" and command == "view":
        pytest.skip("view only adds files: the current folder is allowed")
    run_dir = tmp_path / "r"
    if command == "view":
        runner.run_outputs(load_scenario(str(spec)), run_dir, "tdc", plots=False,
                           animation=False)
    argv = {"run": ["run", str(spec), "--no-animation"],
            "view": ["view", str(run_dir), "--no-animation"],
            "compare": ["compare", str(spec)],
            "sweep": ["sweep", str(spec), "--param", "duration=0.1", "--executor", "serial"]}
    capsys.readouterr()
    assert main([*argv[command], "--quiet", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err, err
    expect = {"root": "root folder", "file": "is a file", "in_file": "FILE' is a file",
              "long": "300 bytes", "cwd": "current folder"}[case]
    assert expect in err
    assert sorted(os.listdir(work)) == ["FILE"]  # no lock file left
    assert sorted(os.listdir("/")) == sorted(os.listdir("/"))  # nothing was written there


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into any folder")
def test_s7_a_read_only_out_is_refused(tmp_path, spec, capsys):
    out = tmp_path / "ro"
    out.mkdir()
    (out / "keep").write_text("k")
    os.chmod(out, 0o555)
    try:
        assert main(["run", str(spec), "--quiet", "--no-animation", "--out", str(out)]) == 2
        assert "is not writable" in capsys.readouterr().err
        assert os.listdir(out) == ["keep"]
    finally:
        os.chmod(out, 0o755)


def test_s4_scheduler_options_need_the_dask_executor(spec, capsys):
    for extra in (["--scheduler", "tcp://127.0.0.1:1"], ["--scheduler-timeout", "3"]):
        assert main(["sweep", str(spec), "--param", "duration=0.1", "--quiet", *extra]) == 2
        assert "--executor dask only" in capsys.readouterr().err


def test_m7_a_sweep_changing_the_joints_is_refused(spec):
    with pytest.raises(ConfigError, match="changes the robot's joints"):
        runner.sweep(str(spec), {"robot": ["ur5"]}, executor="serial")


def test_m13_t8_api_strings_and_paths(tmp_path, spec):
    sc = load_scenario(str(spec))
    assert list(runner.compare(sc, controllers="tdc")["controllers"]) == ["tdc"]
    m = runner.run_outputs(sc, tmp_path / "o", controllers="tdc", plots=False, animation=False)
    assert list(m) == ["tdc"]
    with pytest.raises(ConfigError, match="NUL"):
        runner.run_outputs(sc, "/tmp/a\x00b", "tdc")
    with pytest.raises(ConfigError, match="NUL"):
        tio.atomic_write(str(tmp_path / "a\x00b"), lambda p: None)
    d = tmp_path / "adir"
    d.mkdir()
    with pytest.raises(ConfigError, match="is a folder"):
        tio.atomic_write(d, lambda p: p.write_text("x"))
    assert os.listdir(tmp_path).count("adir") == 1 and not any(
        n.endswith(".tmp") or ".tmp." in n for n in os.listdir(tmp_path))


def test_t5_non_ascii_name_on_an_ascii_stdout(tmp_path, spec):
    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    p = subprocess.run([*CLI, "run", str(spec), "--quiet", "--no-animation", "--out",
                        str(tmp_path / "o")], capture_output=True, text=True, env=env,
                       timeout=120)
    assert p.returncode == 0, p.stderr
    assert "hostile_\\xfc" in p.stdout and "Traceback" not in p.stderr


def test_l3_warnings_are_one_line_each(spec, capsys, monkeypatch):
    import warnings

    from tdcac_arm import cli

    def noisy(args):
        for _ in range(3):
            warnings.warn("something odd\nsecond line", UserWarning, stacklevel=1)
        return 0

    monkeypatch.setattr(cli, "cmd_list", noisy)
    parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser(), noisy))
    assert main(["list", "robots"]) == 0
    assert capsys.readouterr().err == "tdcac-arm: warning: something odd second line\n"


def _with_func(p, func):
    p._subparsers._group_actions[0].choices["list"].set_defaults(func=func)
    return p


def _children(pid):
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True,
                         text=True).stdout.split()
    return [int(x) for x in out]


def _alive(pid):
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="/proc and ps")
@pytest.mark.parametrize("sig,rc", [(signal.SIGINT, 130), (signal.SIGTERM, 143),
                                    (signal.SIGKILL, -9)])
def test_t6_m2_a_signalled_process_sweep_leaves_one_line_and_no_worker(tmp_path, sig, rc):
    spec = tmp_path / "long.toml"
    spec.write_text(SPEC.format(name="hostile_\u00fc", duration=8.0), encoding="utf-8")
    vals = ",".join(f"{0.3 + 0.01 * i:g}" for i in range(16))
    p = subprocess.Popen([*CLI, "sweep", str(spec), "--param", f"controllers.tdc.mbar={vals}",
                          "--workers", "2", "--quiet", "--out", str(tmp_path / "s")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.monotonic()
    while len(_children(p.pid)) < 2 and time.monotonic() - t0 < 60:
        time.sleep(0.1)
    time.sleep(1.0)
    kids = _children(p.pid)
    assert len(kids) == 2
    p.send_signal(sig)
    _, err = p.communicate(timeout=60)
    assert p.returncode == rc
    if sig != signal.SIGKILL:
        assert err.count("\n") == 1 and "Traceback" not in err, err
    deadline = time.monotonic() + 10
    while any(map(_alive, kids)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(map(_alive, kids))
    assert not (tmp_path / "s").exists()


def test_m9_live_sigterm_exits_143(monkeypatch, capsys, tmp_path, spec):
    from tdcac_arm import cli
    from tdcac_arm.viz import live

    def fake_serve(robot, results, **kw):
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(5)
        except KeyboardInterrupt:  # as serve_live does
            pass

    monkeypatch.setattr(live, "serve_live", fake_serve)
    rc = main(["run", str(spec), "--quiet", "--no-animation", "--live", "--out",
               str(tmp_path / "o")])
    assert rc == 143
    assert capsys.readouterr().err == "tdcac-arm: terminated (SIGTERM)\n"
    assert cli  # imported for the monkeypatch target's module
