"""``ltl-envs``: look at what the environments do.

``ltl-envs show CORPUS --formula ID --out episode.gif`` runs one Craft episode of the given formula
with a random policy or the exact planner and writes a GIF (or, with ``--out frames/``, one PNG per
step).
"""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np
from PIL import Image

from .errors import LtlEnvsError


@click.group()
def main() -> None:
    """Batched LTL environments (Symbol, Craft)."""


@main.command()
@click.argument("corpus", type=click.Path(dir_okay=False))
@click.option("--formula", "formula_id", type=int, required=True, help="Corpus row id.")
@click.option("--split", default=None, help="Split holding the formula (default: found by id).")
@click.option("--policy", type=click.Choice(["planner", "random"]), default="planner",
              show_default=True)
@click.option("--out", type=click.Path(), required=True,
              help="A .gif file, or a folder for PNG frames.")
@click.option("--seed", type=int, default=0, show_default=True)
def show(corpus: str, formula_id: int, split: str | None, policy: str, out: str, seed: int) -> None:
    """Render one Craft episode of formula ID."""
    from ltl_datagen.corpus import read_corpus
    from ltl_datagen.errors import LtlDatagenError
    from ltl_datagen.files import atomic_write

    from .craft.env import CraftVectorEnv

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
    target = Path(out)
    if target.suffix.lower() == ".gif":
        images = [Image.fromarray(f) for f in frames]
        atomic_write(target, lambda tmp: images[0].save(
            tmp, save_all=True, append_images=images[1:], duration=500, loop=0))
    else:
        target.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(frames):
            Image.fromarray(f).save(target / f"frame_{i:03d}.png")
    click.echo(f"formula {formula_id}: {outcome}, return {total:.3f}, "
               f"shortest {int(env.shortest[0])}, {len(frames)} frames -> {target}")


if __name__ == "__main__":
    main()
