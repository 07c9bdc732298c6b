"""docs/reliability.md §25: outputs are written atomically; a failed write leaves the old file intact."""

import pytest

from boresight._atomic import write_text_atomic


def test_write_creates_parents_and_replaces(tmp_path):
    target = tmp_path / "a" / "b" / "result.json"
    write_text_atomic(target, "first")
    write_text_atomic(target, "second")
    assert target.read_text() == "second"
    assert [p.name for p in target.parent.iterdir()] == ["result.json"]


def test_failed_write_leaves_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "result.json"
    target.write_text("old")

    with pytest.raises(TypeError, match=r"write\(\) argument must be str"):
        write_text_atomic(target, 12345)  # not a str: the write fails
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]
