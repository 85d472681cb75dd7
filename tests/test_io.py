"""tdcac_arm.io: atomic writes (the old file survives a failing writer, no temp file is left,
the usual file mode), output directories, and TOML reading with errors naming the file."""

import os
import stat

import pytest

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
    assert str(info.value).startswith(f"file {str(tmp_path)!r} cannot be read")
