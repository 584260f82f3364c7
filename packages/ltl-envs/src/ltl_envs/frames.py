"""Writing rendered episodes for people: a GIF, or a folder of one PNG per step.

Shared by ``ltl-envs show`` and ``ltl-agent show``. Output safety: the GIF is written atomically;
a frames folder is filled under a temporary name next to the target and renamed into place, so a
folder never mixes the frames of two episodes and an interrupted run leaves no half-written
folder. An existing target is replaced only with ``force``, and a folder only if it holds nothing
but frames of an earlier ``show``. The checks raise ``click.BadParameter`` for ``--out``: they
run before an episode, in the commands' terms.
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from pathlib import Path

import click
from PIL import Image

#: Names of the frames ``show`` writes into a folder (the only files ``force`` may replace).
FRAME_NAME = re.compile(r"frame_\d{3,}\.png")


def write_images(target: Path, as_gif: bool, images: list[Image.Image]) -> None:
    """``images`` as the GIF ``target`` or as ``frame_NNN.png`` in the folder ``target``."""
    (_write_gif if as_gif else _write_frames)(target, images)


def output_target(out: str, force: bool) -> tuple[Path, bool]:
    """Decide what ``--out`` names (a GIF file or a frames folder) and refuse, before the episode
    runs, a target that would be the wrong kind or would overwrite something without --force."""
    target = Path(out)
    folder = out.endswith(("/", os.sep)) or not target.suffix
    for above in target.absolute().parents:
        if above.exists():
            if not above.is_dir():
                raise click.BadParameter(f"{out}: {above} is not a folder", param_hint="--out")
            break
    if not folder and target.suffix.lower() != ".gif":
        bare = str(target.with_suffix(""))
        raise click.BadParameter(
            f"{out!r} has suffix {target.suffix!r}: give a .gif file, or a folder for one PNG per "
            f"step (a path ending in '/' or without a suffix, e.g. {bare!r})",
            param_hint="--out",
        )
    if not folder:
        if target.is_dir():
            raise click.BadParameter(
                f"{out} is a folder; give a .gif file path (or '{out}/' for PNG frames in it)",
                param_hint="--out",
            )
        if target.exists() and not force:
            raise click.BadParameter(f"{out} exists; pass --force to replace it",
                                     param_hint="--out")
        return target, True
    if target.exists() and not target.is_dir():
        raise click.BadParameter(f"{out} exists and is not a folder", param_hint="--out")
    here = Path.cwd().resolve()
    if target.resolve() in (here, *here.parents):
        raise click.BadParameter(
            f"{out!r} is the current folder or holds it; name a new folder for the frames",
            param_hint="--out",
        )
    if target.is_dir():
        entries = sorted(target.iterdir())
        if entries and not force:
            raise click.BadParameter(
                f"folder {out} is not empty; pass --force to replace the frames in it",
                param_hint="--out",
            )
        others = [p.name for p in entries if not (FRAME_NAME.fullmatch(p.name) and p.is_file())]
        if others:
            raise click.BadParameter(
                f"folder {out} holds {others[0]!r}, which is not a frame written by "
                "`show`; only a folder of frames is replaced: choose another folder",
                param_hint="--out",
            )
    return target, False


def _write_gif(target: Path, images: list[Image.Image]) -> None:
    from ltl_datagen.files import atomic_write

    atomic_write(target, lambda tmp: images[0].save(
        tmp, format="GIF", save_all=True, append_images=images[1:], duration=500, loop=0))


def _write_frames(target: Path, images: list[Image.Image]) -> None:
    """Write ``frame_NNN.png`` into a new folder beside ``target``, then rename it to ``target``
    (an existing frames folder is moved aside first and deleted after the swap)."""
    parent = target.parent
    parent.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex[:8]
    # os.mkdir, not tempfile.mkdtemp: the folder gets the permissions of a plain mkdir (umask).
    fresh = parent / f".{target.name}.{tag}.tmp"
    os.mkdir(fresh)
    try:
        for i, image in enumerate(images):
            image.save(fresh / f"frame_{i:03d}.png")
        if target.is_dir():
            old = parent / f".{target.name}.{tag}.old"
            os.rename(target, old)
            try:
                os.rename(fresh, target)
            except BaseException:
                os.rename(old, target)
                raise
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.rename(fresh, target)
    except BaseException:
        shutil.rmtree(fresh, ignore_errors=True)
        raise

