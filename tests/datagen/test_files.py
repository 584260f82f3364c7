"""Atomic writes: a failed write leaves the old file (or nothing) and no temporary behind."""

from __future__ import annotations

import pytest

from ltl_datagen.files import atomic_write, atomic_write_text


def test_atomic_write_replaces_the_target_and_keeps_the_suffix(tmp_path):
    target = tmp_path / "sub" / "figure.png"
    seen = []
    atomic_write(target, lambda tmp: (seen.append(tmp.suffix), tmp.write_bytes(b"new")))
    assert target.read_bytes() == b"new" and seen == [".png"]
    assert [p.name for p in target.parent.iterdir()] == ["figure.png"]


def test_permissions_are_those_of_a_plain_open_or_of_the_replaced_file(tmp_path):
    plain = tmp_path / "plain.txt"
    plain.write_text("x")
    target = atomic_write_text(tmp_path / "new.txt", "x")
    assert target.stat().st_mode & 0o777 == plain.stat().st_mode & 0o777
    target.chmod(0o640)
    atomic_write_text(target, "y")
    assert target.stat().st_mode & 0o777 == 0o640


def test_a_failing_writer_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "results.json"
    atomic_write_text(target, "old")

    def half_then_crash(tmp):
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_crash)
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]
