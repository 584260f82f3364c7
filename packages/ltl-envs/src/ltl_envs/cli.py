"""``ltl-envs``: look at what the environments do.

``ltl-envs show CORPUS --formula ID --out episode.gif`` runs one Craft episode of the given formula
with a random policy or the exact planner and writes a GIF (or, with ``--out frames/``, one PNG per
step).

Output safety (:mod:`ltl_envs.frames`): the GIF is written atomically, a frames folder replaced
as a whole, an existing target only with ``--force``.
"""

from __future__ import annotations

import click
import numpy as np
from PIL import Image

from .checks import SEED_END
from .errors import LtlEnvsError
from .frames import output_target, write_images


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
    from .craft.episode import record

    target, as_gif = output_target(out, force)
    try:
        c = read_corpus(corpus)
        if split is None:
            split = c.find(formula_id).split
        env = CraftVectorEnv(c, split, 1, selection=lambda _rng, ids: formula_id, seed=seed,
                             render_mode="rgb_array", autoreset=False)
        obs, _ = env.reset(seed=seed)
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

    def act(t: int, _obs) -> int:
        return int(plan[t]) if policy == "planner" and plan[t] >= 0 else int(rng.integers(5))

    episode = record(env, obs, act)
    frames = episode.frames
    images = [Image.fromarray(f) for f in frames]
    try:
        write_images(target, as_gif, images)
    except OSError as exc:
        raise click.ClickException(f"cannot write {out}: {exc.strerror or exc}") from None
    click.echo(f"formula {formula_id}: {episode.result}, return {episode.total:.3f}, "
               f"shortest {int(env.shortest[0])}, {len(frames)} frames -> {target}")


if __name__ == "__main__":
    main()
