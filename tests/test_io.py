"""tdcac_arm.io: atomic writes (the old file survives a failing writer, no temp file is left,
the usual file mode without touching the umask, fsync before rename), output directories,
TOML reading with errors naming the file, strict JSON, and output folders replaced as a
whole (old or new set, locked, leftovers of a killed run repaired)."""

import os
import stat
from pathlib import Path

import pytest

from tdcac_arm import outdir as tout
from tdcac_arm import ConfigError, FormatError
from tdcac_arm.io import atomic_write, atomic_write_text, ensure_dir, load_toml


# ------------------------------------------------------------------------ atomic_write
def test_interrupted_write_keeps_the_good_file(tmp_path):
    from tdcac_arm.io import atomic_write

    target = tmp_path / "metrics.json"
    target.write_text("good")

    def crash(tmp):
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, crash)
    assert target.read_text() == "good"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


def test_a_failing_writer_leaves_the_old_file_and_no_temp_file(tmp_path):
    target = tmp_path / "result.npz"
    target.write_bytes(b"old contents")
    given = []

    def fail(tmp):
        given.append(tmp)
        assert tmp.parent == tmp_path and tmp != target and tmp.exists()  # a sibling temp file
        tmp.write_bytes(b"partial")
        raise ValueError("writer failed")

    with pytest.raises(ValueError, match="writer failed"):
        atomic_write(target, fail)
    assert target.read_bytes() == b"old contents"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.npz"]
    assert not given[0].exists()


def test_a_failing_first_write_leaves_nothing(tmp_path):
    def fail(tmp):
        raise OSError("disk full")

    with pytest.raises(OSError, match="disk full"):
        atomic_write(tmp_path / "new.json", fail)
    assert list(tmp_path.iterdir()) == []


def test_a_successful_write_replaces_the_file(tmp_path):
    target = tmp_path / "metrics.json"
    target.write_text("old")
    assert atomic_write(target, lambda tmp: tmp.write_text("new")) == target
    assert target.read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["metrics.json"]
    text = "error 0.6 \u00b5m\n"
    assert atomic_write_text(tmp_path / "t.txt", text).read_bytes() == text.encode("utf-8")


def test_atomic_write_creates_the_parent_directories(tmp_path):
    target = tmp_path / "a" / "b" / "out.txt"
    atomic_write_text(target, "x")
    assert target.read_text() == "x"


@pytest.mark.parametrize("umask", [0o022, 0o027, 0o077])
def test_file_mode_is_the_usual_umask_mode(tmp_path, umask):
    """mkstemp creates 0600; the written file gets 0666 & ~umask like open() would."""
    old = os.umask(umask)
    try:
        p = atomic_write_text(tmp_path / "out.txt", "x")
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
    finally:
        os.umask(old)
    mode = stat.S_IMODE(p.stat().st_mode)
    assert mode == 0o666 & ~umask
    assert mode == stat.S_IMODE(plain.stat().st_mode)


# -------------------------------------------------------------------------- ensure_dir
def test_ensure_dir_creates_parents_and_accepts_an_existing_directory(tmp_path):
    p = tmp_path / "x" / "y"
    assert ensure_dir(p) == p and p.is_dir()
    assert ensure_dir(str(p)) == p  # again, and from a str


def test_ensure_dir_under_a_file_is_a_config_error_naming_the_path(tmp_path):
    (tmp_path / "file").write_text("x")
    bad = tmp_path / "file" / "sub"
    with pytest.raises(ConfigError) as info:
        ensure_dir(bad)
    assert info.value.field == "output directory" and info.value.value == str(bad)
    assert str(bad) in str(info.value) and "cannot be created" in str(info.value)


def test_ensure_dir_on_an_unwritable_directory_is_a_config_error(tmp_path, monkeypatch):
    # the tests may run as root, for whom chmod does not stop writing: fake the access check
    import tdcac_arm.io as io_module

    monkeypatch.setattr(io_module.os, "access", lambda path, mode: False)
    with pytest.raises(ConfigError) as info:
        ensure_dir(tmp_path)
    assert info.value.value == str(tmp_path) and "is not writable" in str(info.value)


# --------------------------------------------------------------------------- load_toml
def test_load_toml_reads_a_table(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text('robot = "linear_motor"\nduration = 0.5\n[controllers.tdc]\nmbar = 0.3\n')
    assert load_toml(p) == {"robot": "linear_motor", "duration": 0.5,
                            "controllers": {"tdc": {"mbar": 0.3}}}
    assert load_toml(str(p)) == load_toml(p)


def test_load_toml_missing_file_is_a_format_error_naming_it(tmp_path):
    p = tmp_path / "none.toml"
    with pytest.raises(FormatError) as info:
        load_toml(p, "scenario file")
    assert str(info.value) == f"scenario file {str(p)!r} does not exist"


@pytest.mark.parametrize("content", [b"robot = [unclosed", b"a = 1\na = 2\n", b"x = \"\xff\xfe\"\n"],
                         ids=["unclosed", "duplicate_key", "not_utf8"])
def test_load_toml_bad_toml_is_a_format_error_naming_it(tmp_path, content):
    p = tmp_path / "bad.toml"
    p.write_bytes(content)
    with pytest.raises(FormatError) as info:
        load_toml(p, "robot file")
    assert str(info.value).startswith(f"robot file {str(p)!r} is not valid TOML: ")


def test_load_toml_unreadable_path_is_a_format_error_naming_it(tmp_path):
    with pytest.raises(FormatError) as info:
        load_toml(tmp_path)  # a directory
    assert str(info.value).startswith(f"file {str(tmp_path)!r} is a directory")


def test_load_toml_accepts_a_utf8_byte_order_mark(tmp_path):
    p = tmp_path / "bom.toml"
    p.write_bytes(b"\xef\xbb\xbfrobot = \"linear_motor\"\n")
    assert load_toml(p) == {"robot": "linear_motor"}


# --------------------------------------------------------- race-free mode, fsync order
def test_atomic_write_never_touches_the_process_umask(tmp_path, monkeypatch):
    """os.umask is process-wide: setting it to read it would race with other threads."""
    def forbidden(mask):
        raise AssertionError("os.umask called")

    monkeypatch.setattr(os, "umask", forbidden)
    p = atomic_write_text(tmp_path / "x.txt", "x")
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    assert stat.S_IMODE(p.stat().st_mode) == stat.S_IMODE(plain.stat().st_mode)


def test_atomic_write_fsyncs_the_data_before_the_rename(tmp_path, monkeypatch):
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (calls.append("replace"), real_replace(a, b))[1])
    atomic_write_text(tmp_path / "x.txt", "x")
    assert calls == ["fsync", "replace"]


# ------------------------------------------------------------------ strict JSON
def test_strict_json_writes_null_and_a_reason_for_non_finite_numbers():
    import json

    import numpy as np

    from tdcac_arm.io import strict_json

    text = strict_json({"a": [1.0, float("nan")], "b": {"c": np.float64(np.inf)},
                        "d": -float("inf"), "e": np.int64(3), "f": (1, 2)})

    def refuse(c):
        raise ValueError(c)

    d = json.loads(text, parse_constant=refuse)
    assert d["a"] == [1.0, None] and d["b"] == {"c": None} and d["d"] is None
    assert d["e"] == 3 and d["f"] == [1, 2]
    assert d["null_reasons"] == {"a[1]": "not a finite number (NaN)",
                                 "b.c": "not a finite number (Infinity)",
                                 "d": "not a finite number (-Infinity)"}
    assert "null_reasons" not in json.loads(strict_json({"x": 1.5}))


# ------------------------------------------------------------ output transaction
def make_set(folder, **files):
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        (folder / name).write_text(text)
    return folder


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


OWNED = ("result*.npz", "metrics.json")


def test_a_transaction_replaces_the_whole_folder(tmp_path):
    out = make_set(tmp_path / "out", **{"notes.txt": "mine"})
    with tout.output_transaction(out, OWNED) as stage:  # the first run: its files go in the manifest
        for name in ("result.npz", "result_tdcac.npz", "metrics.json"):
            (stage / name).write_text("old")
    with tout.output_transaction(out, OWNED) as stage:
        assert stage.parent == tmp_path and stage.name.startswith(".out.new-")
        assert [n for n in listing(stage) if n != tout.MANIFEST] == ["notes.txt"]  # user file kept
        (stage / "result.npz").write_text("new")
        (stage / "metrics.json").write_text("new")
        assert (out / "result_tdcac.npz").read_text() == "old"  # old set intact meanwhile
    assert [n for n in listing(out) if n != tout.MANIFEST] == ["metrics.json", "notes.txt",
                                                              "result.npz"]  # no result_tdcac.npz
    assert (out / "result.npz").read_text() == "new" and (out / "notes.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, ValueError])
def test_a_failed_transaction_leaves_the_old_set_and_no_staging_folder(tmp_path, exc):
    out = make_set(tmp_path / "out", **{"result.npz": "old", "metrics.json": "old"})
    with pytest.raises(exc):
        with tout.output_transaction(out, OWNED) as stage:
            (stage / "result.npz").write_text("new")
            raise exc
    assert listing(out) == ["metrics.json", "result.npz"]
    assert (out / "result.npz").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]


def test_the_fallback_swap_without_rename_exchange(tmp_path, monkeypatch):
    monkeypatch.setattr(tout, "_exchange", lambda a, b: False)
    out = make_set(tmp_path / "out", **{"result.npz": "old"})
    with tout.output_transaction(out, OWNED) as stage:
        (stage / "result.npz").write_text("new")
    assert (out / "result.npz").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]


def test_a_kill_between_the_two_renames_is_repaired_by_the_next_run(tmp_path):
    """The fallback swap's one window: out renamed aside, the stage not yet in place."""
    aside = make_set(tmp_path / ".out.old-0123abcd", **{"result.npz": "old"})
    make_set(tmp_path / ".out.new-4567abcd", **{"result.npz": "half"})
    out = tmp_path / "out"
    with pytest.raises(RuntimeError):
        with tout.output_transaction(out, OWNED):
            assert (out / "result.npz").read_text() == "old"  # moved back first
            raise RuntimeError
    assert not aside.exists() and listing(out) == ["result.npz"]
    assert (out / "result.npz").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]


def test_a_second_writer_is_refused_while_the_folder_is_locked(tmp_path):
    out = tmp_path / "out"
    with tout.output_transaction(out, OWNED):
        with pytest.raises(ConfigError, match="another tdcac-arm command is writing") as info:
            with tout.output_transaction(out, OWNED):
                pass
        with pytest.raises(ConfigError, match="another tdcac-arm command"):
            with tout.output_folder(out):
                pass
    assert info.value.field == "--out"
    with tout.output_folder(out):  # released
        pass


def test_a_transaction_keeps_the_folder_mode(tmp_path):
    out = make_set(tmp_path / "out", **{"result.npz": "old"})
    os.chmod(out, 0o750)
    with tout.output_transaction(out, OWNED) as stage:
        (stage / "result.npz").write_text("new")
    assert stat.S_IMODE(out.stat().st_mode) == 0o750


@pytest.mark.parametrize("case", ["file", "cwd", "parent_of_cwd"])
def test_a_transaction_refuses_an_unsuitable_folder(tmp_path, monkeypatch, case):
    (tmp_path / "a" / "b").mkdir(parents=True)
    (tmp_path / "f").write_text("x")
    monkeypatch.chdir(tmp_path / "a" / "b")
    out = {"file": tmp_path / "f", "cwd": Path("."), "parent_of_cwd": tmp_path / "a"}[case]
    with pytest.raises(ConfigError) as info:
        with tout.output_transaction(out, OWNED):
            pass
    assert info.value.field == "--out"
    assert (tmp_path / "f").read_text() == "x" and (tmp_path / "a" / "b").is_dir()


def test_output_folder_removes_stale_temp_files_only(tmp_path):
    out = make_set(tmp_path / "out", **{"sweep.json": "old", ".hidden": "mine"})
    (out / ".sweep.json.99-0123abcd.tmp.json").write_text("{")
    with tout.output_folder(out) as folder:
        assert folder == out
    assert listing(out) == [".hidden", "sweep.json"]


def test_a_failing_second_rename_of_the_fallback_puts_the_old_set_back(tmp_path, monkeypatch):
    monkeypatch.setattr(tout, "_exchange", lambda a, b: False)
    out = make_set(tmp_path / "out", **{"result.npz": "old"})
    real = os.rename

    def rename(a, b):
        if Path(a).name.startswith(".out.new-"):
            raise OSError(5, "I/O error")
        real(a, b)

    monkeypatch.setattr(os, "rename", rename)
    with pytest.raises(OSError):
        with tout.output_transaction(out, OWNED) as stage:
            (stage / "result.npz").write_text("new")
    assert (out / "result.npz").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "out"]
