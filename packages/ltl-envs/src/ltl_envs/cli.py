"""``ltl-envs``: look at what the environments do.

``ltl-envs show CORPUS --formula ID --out episode.gif`` runs one Craft episode of the given formula
with a random policy or the exact planner and writes a GIF (or, with ``--out frames/``, one PNG per
step).

Output safety: the GIF is written atomically; a frames folder is filled under a temporary name
next to the target and renamed into place, so a folder never mixes the frames of two episodes and
an interrupted run leaves no half-written folder. An existing target is replaced only with
``--force``, and a folder only if it holds nothing but frames of an earlier ``show``.
"""

from __future__ import annotations

import os
import re
import shutil
import uuid
from pathlib import Path

import click
import numpy as np
from PIL import Image

from .checks import SEED_END
from .errors import LtlEnvsError

#: Names of the frames ``show`` writes into a folder (the only files ``--force`` may replace).
FRAME_NAME = re.compile(r"frame_\d{3,}\.png")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="ltl-envs", prog_name="ltl-envs")
def main() -> None:
    """Batched LTL environments (Symbol, Craft)."""


@main.command()
@click.argument("corpus", type=click.Path(dir_okay=False))
@click.option("--formula", "formula_id", type=int, required=True, help="Corpus row id.")
@click.option("--split", default=None, help="Split holding the formula (default: found by id).")
@click.option("--policy", type=click.Choice(["planner", "random"]), default="planner",
              show_default=True,
              help="The exact planner's optimal actions, or uniform random ones. Where the planner "
                   "has no plan (the formula is unsolvable on the episode's map) the episode acts "
                   "randomly and a warning says so.")
@click.option("--out", required=True, metavar="PATH",
              help="A .gif file, or a folder for one PNG per step: a path ending in '/' or "
                   "without a suffix (other suffixes are refused).")
@click.option("--force", is_flag=True,
              help="Replace an existing --out: a GIF file, or a folder that holds only the "
                   "frame_NNN.png files of an earlier show (any other file in it is never "
                   "deleted: such a folder is refused).")
@click.option("--seed", type=click.IntRange(0, SEED_END - 1), default=0, show_default=True,
              help="Episode seed (map and random actions), in [0, 2**64).")
def show(corpus: str, formula_id: int, split: str | None, policy: str, out: str, force: bool,
         seed: int) -> None:
    """Render one Craft episode of formula ID.

    The GIF is written atomically; frames are written into a new folder that then replaces
    --out as a whole, so a folder never mixes the frames of two episodes.
    """
    from ltl_datagen.corpus import read_corpus
    from ltl_datagen.errors import LtlDatagenError

    from .craft.env import CraftVectorEnv

    target, as_gif = _output_target(out, force)
    try:
        c = read_corpus(corpus)
        if split is None:
            split = c.find(formula_id).split
        env = CraftVectorEnv(c, split, 1, selection=lambda _rng, ids: formula_id, seed=seed,
                             render_mode="rgb_array", autoreset=False)
        env.reset(seed=seed)
    except (LtlEnvsError, LtlDatagenError) as exc:
        raise click.ClickException(str(exc)) from None
    plan = env.optimal_actions()[0]
    if policy == "planner" and plan[0] < 0:
        tries = env.unsolvable.get(formula_id)
        where = f"any of the {tries} maps tried" if tries else "this map"
        click.echo(
            f"warning: the planner finds no plan for formula {formula_id} within {env.horizon} "
            f"steps on {where}; this episode acts randomly", err=True,
        )
    rng = np.random.default_rng(seed)
    frames = [env.render_env(0)]
    total, outcome = 0.0, "running"
    for t in range(env.horizon):
        a = int(plan[t]) if policy == "planner" and plan[t] >= 0 else int(rng.integers(5))
        _, r, term, _, info = env.step(np.array([a]))
        total += float(r[0])
        frames.append(env.render_env(0))
        if term[0]:
            outcome = "success" if info["success"][0] else (
                "violation" if info["violation"][0] else "failure")
            break
    images = [Image.fromarray(f) for f in frames]
    try:
        if as_gif:
            _write_gif(target, images)
        else:
            _write_frames(target, images)
    except OSError as exc:
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}") from None
    click.echo(f"formula {formula_id}: {outcome}, return {total:.3f}, "
               f"shortest {int(env.shortest[0])}, {len(frames)} frames -> {target}")


def _output_target(out: str, force: bool) -> tuple[Path, bool]:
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
                "`ltl-envs show`; only a folder of frames is replaced: choose another folder",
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


if __name__ == "__main__":
    main()
