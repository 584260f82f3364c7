"""``ltl-envs show``: what --out may name, that nothing is overwritten or mixed, and that every
bad input is one ``Error:`` line with a non-zero exit (never a traceback)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from click.testing import CliRunner
from PIL import Image

from ltl_datagen.corpus import write_formula_list
from ltl_datagen.domains import CRAFT
from ltl_envs.cli import main


def _show(corpus: str, *args: str, formula: int = 0):
    return CliRunner().invoke(main, ["show", corpus, "--formula", str(formula), *args])


def _assert_one_line_error(result, text: str) -> None:
    assert result.exit_code != 0
    assert isinstance(result.exception, SystemExit), result.exception
    assert "Traceback" not in result.output
    errors = [line for line in result.output.splitlines() if line.startswith("Error:")]
    assert len(errors) == 1 and text in errors[0], result.output


def _frames(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


def test_help_flag_and_version():
    runner = CliRunner()
    for args in (["-h"], ["show", "-h"]):
        result = runner.invoke(main, args, prog_name="ltl-envs")
        assert result.exit_code == 0 and result.output.startswith("Usage: ltl-envs")
    result = runner.invoke(main, ["--version"])
    assert result.exit_code == 0 and "ltl-envs, version" in result.output


def test_bad_out_targets_and_seed_are_refused_before_anything_is_written(tmp_path, craft_corpus):
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "dir.gif").mkdir()
    (tmp_path / "old.gif").write_text("my old gif")
    cases = [
        ("afile", "afile exists and is not a folder"),
        ("dir.gif", "dir.gif is a folder"),
        ("ep.png", "has suffix '.png': give a .gif file, or a folder"),
        ("old.gif", "old.gif exists; pass --force"),
        ("afile/ep.gif", "afile is not a folder"),
        ("afile/frames/", "afile is not a folder"),
    ]
    for out, text in cases:
        _assert_one_line_error(_show(craft_corpus, "--out", str(tmp_path / out)), text)
    _assert_one_line_error(
        _show(craft_corpus, "--out", str(tmp_path / "ep.gif"), "--seed", "-1"), "--seed"
    )
    assert (tmp_path / "afile").read_text() == "mine"
    assert (tmp_path / "old.gif").read_text() == "my old gif"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "dir.gif", "old.gif"]


def test_out_naming_the_current_folder_is_refused(tmp_path, craft_corpus, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for out in (".", "", ".."):
        _assert_one_line_error(_show(craft_corpus, "--out", out), "current folder")


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs /proc")
def test_unwritable_out_is_a_one_line_error(craft_corpus):
    _assert_one_line_error(_show(craft_corpus, "--out", "/proc/ltl-envs-ep.gif"), "cannot write")
    _assert_one_line_error(_show(craft_corpus, "--out", "/proc/ltl-envs-frames/"), "cannot write")


def test_gif_has_one_frame_per_step_and_force_replaces_it(tmp_path, craft_corpus):
    out = tmp_path / "ep.gif"
    result = _show(craft_corpus, "--out", str(out))
    assert result.exit_code == 0, result.output
    n = int(result.output.split(" frames")[0].rsplit(" ", 1)[1])
    with Image.open(out) as gif:
        assert gif.format == "GIF" and gif.n_frames == n
    result = _show(craft_corpus, "--out", str(out), "--policy", "random", "--force")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ep.gif"]  # no temp file left


def test_frames_folder_never_mixes_episodes(tmp_path, craft_corpus):
    out = tmp_path / "frames"
    # Formula 5 is "!bin U toolshed": the planner's episode runs the whole horizon, the random
    # one of seed 1 violates after 3 steps (4 frames).
    first = _show(craft_corpus, "--out", str(out), formula=5)
    assert first.exit_code == 0, first.output
    planner_frames = _frames(out)
    assert planner_frames == [f"frame_{i:03d}.png" for i in range(16)]
    _assert_one_line_error(_show(craft_corpus, "--out", str(out), "--policy", "random", formula=5),
                           "not empty; pass --force")
    assert _frames(out) == planner_frames
    again = _show(craft_corpus, "--out", str(out), "--policy", "random", "--seed", "1", "--force",
                  formula=5)
    assert again.exit_code == 0, again.output
    assert "violation" in again.output and "4 frames" in again.output
    assert _frames(out) == [f"frame_{i:03d}.png" for i in range(4)]
    assert _frames(tmp_path) == ["frames"]  # the temporary and the old folder are gone


def test_force_never_deletes_a_folder_with_other_files(tmp_path, craft_corpus):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    _assert_one_line_error(_show(craft_corpus, "--out", f"{out}/", "--force"), "'notes.txt'")
    assert _frames(out) == ["notes.txt"]


def test_a_path_ending_in_slash_is_a_frames_folder_even_with_a_suffix(tmp_path, craft_corpus):
    result = _show(craft_corpus, "--out", f"{tmp_path / 'run.v2'}/")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "run.v2" / "frame_000.png").is_file()


def test_planner_without_a_plan_warns_that_it_acts_randomly(tmp_path, craft_corpus):
    unsolvable = tmp_path / "unsolvable.parquet"
    write_formula_list(unsolvable, {"train": ["G gem & G !gem"]}, CRAFT)
    result = _show(str(unsolvable), "--out", str(tmp_path / "u.gif"))
    assert result.exit_code == 0, result.output
    assert "warning: the planner finds no plan for formula 0" in result.stderr
    assert "acts randomly" in result.stderr
    solvable = _show(craft_corpus, "--out", str(tmp_path / "s.gif"))
    assert solvable.exit_code == 0 and "warning" not in solvable.stderr
