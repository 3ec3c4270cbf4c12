"""``lego_slam.core.atomic``: outputs replace their target whole or not at all; wrong kinds of target are refused."""

from __future__ import annotations

import pytest

from lego_slam.core.atomic import (
    OutputPathError,
    atomic_files,
    atomic_path,
    check_output_folder,
    check_target,
    write_text,
)
from lego_slam.core.errors import LegoSlamError


def test_write_replaces_the_file_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "out.txt"
    write_text(target, "old")
    write_text(target, "new")
    assert target.read_text() == "new"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_an_error_half_way_keeps_the_previous_file(tmp_path):
    target = tmp_path / "out.txt"
    write_text(target, "old")
    with pytest.raises(RuntimeError, match="half way"):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("half way")
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_a_folder_where_a_file_is_expected_is_refused_before_writing(tmp_path):
    folder = tmp_path / "emptydir"
    folder.mkdir()
    with pytest.raises(OutputPathError) as info:
        with atomic_path(folder) as tmp:
            tmp.write_text("never")  # pragma: no cover - the check comes first
    # one clear message naming the target, no temporary path in it
    assert str(info.value) == f"{folder}: is a folder; give a file name"
    assert isinstance(info.value, LegoSlamError) and isinstance(info.value, OSError)
    assert list(folder.iterdir()) == [] and [p.name for p in tmp_path.iterdir()] == ["emptydir"]


def test_a_file_where_a_folder_is_expected_is_refused_and_kept(tmp_path):
    precious = tmp_path / "notes.txt"
    precious.write_text("keep me")
    with pytest.raises(OutputPathError, match="notes.txt: is a file; give a folder name"):
        with atomic_path(precious, directory=True) as tmp:
            tmp.mkdir()  # pragma: no cover
    assert precious.read_text() == "keep me"
    assert [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


def test_a_parent_that_is_a_file_is_named(tmp_path):
    (tmp_path / "afile").write_text("x")
    with pytest.raises(OutputPathError, match=r"afile/sub/x.tum: .*afile is a file, not a folder"):
        write_text(tmp_path / "afile" / "sub" / "x.tum", "y")
    assert (tmp_path / "afile").read_text() == "x"


def test_check_target_accepts_new_and_replaceable_paths(tmp_path):
    (tmp_path / "old.txt").write_text("x")
    (tmp_path / "bag").mkdir()
    assert check_target(tmp_path / "new" / "deeper" / "a.txt") == tmp_path / "new" / "deeper" / "a.txt"
    assert check_target(tmp_path / "old.txt") == tmp_path / "old.txt"
    assert check_target(tmp_path / "bag", directory=True) == tmp_path / "bag"
    assert not (tmp_path / "new").exists()  # checking creates nothing


def test_a_set_of_files_is_replaced_together_or_not_at_all(tmp_path):
    a, b = tmp_path / "m.yaml", tmp_path / "m.pgm"
    with atomic_files(a, b) as (ta, tb):
        ta.write_text("old a")
        tb.write_text("old b")
    with pytest.raises(RuntimeError, match="second"):
        with atomic_files(a, b) as (ta, tb):
            ta.write_text("new a")
            raise RuntimeError("second file failed")
    assert (a.read_text(), b.read_text()) == ("old a", "old b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.pgm", "m.yaml"]


def test_a_failed_folder_output_keeps_the_old_folder(tmp_path):
    out = tmp_path / "run"
    with atomic_path(out, directory=True) as tmp:
        tmp.mkdir()
        (tmp / "params.yaml").write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_path(out, directory=True) as tmp:
            tmp.mkdir()
            (tmp / "params.yaml").write_text("half")
            raise RuntimeError("the run failed")
    assert (out / "params.yaml").read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def test_a_device_is_no_file_target_and_a_failed_write_names_the_target(tmp_path):
    with pytest.raises(OutputPathError, match="/dev/full: is not a regular file"):
        check_target("/dev/full")
    with pytest.raises(OutputPathError, match=r"^/proc/nothere/x\.txt: cannot write it"):
        write_text("/proc/nothere/x.txt", "x")


def test_only_an_earlier_output_folder_may_be_replaced(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    with pytest.raises(OutputPathError, match="is not an earlier output"):
        check_output_folder(mine, ("params.yaml",))
    (mine / "params.yaml").write_text("earlier run")
    assert check_output_folder(mine, ("params.yaml",)) == mine
    assert check_output_folder(tmp_path / "new", ("params.yaml",)) == tmp_path / "new"
