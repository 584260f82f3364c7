"""Drawing a Craft environment for people (``render_mode="rgb_array"``, ``ltl-envs show``).

Each object kind has a colour and a letter; the robot is a dark disc with a notch towards its
direction; held items and the bin's contents are listed below the grid, then the formula (raw and
as the DFA runs it, after closer-until) and the step, DFA state and last reward. :func:`text`
is the same grid as lines of characters, for terminals (``ltl-agent run``).

Both draw a :class:`Scene`, a snapshot of one environment that the environment builds
(``CraftVectorEnv.scene``): this module knows the world's layout (:mod:`.world`) but not the
environment class, so that class imports it without a cycle, and a scene draws without one.
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from . import world as W

CELL = 40
COLOURS = {
    "tree": (46, 139, 87), "toolshed": (160, 82, 45), "workbench": (205, 133, 63),
    "factory": (112, 128, 144), "bin": (70, 70, 200), "gold": (255, 200, 0),
    "grass": (124, 252, 0), "silver": (192, 192, 192), "gem": (220, 20, 160),
}
LETTERS = {"tree": "T", "toolshed": "S", "workbench": "W", "factory": "F", "bin": "B",
           "gold": "g", "grass": "r", "silver": "s", "gem": "m"}
_NOTCH = {0: (0, -1), 1: (0, 1), 2: (-1, 0), 3: (1, 0)}
#: The robot in :func:`text`, pointing in its direction (up, down, left, right).
ROBOT_TEXT = "^v<>"


@dataclass(frozen=True)
class Scene:
    """What a person sees of one Craft environment at one step."""

    objects: np.ndarray  # (9,) cell of each object, ``world.OBJECTS`` order
    status: np.ndarray  # (4,) per resource: 0 on the map, 1 held, 2 in the bin
    pos: int
    dir: int
    t: int
    horizon: int
    q: int  # DFA state
    shortest: int  # the planner's shortest solution from the episode's start (-1: none)
    formula: str
    run_formula: str  # as the DFA runs it, after closer-until


def draw(scene: Scene) -> np.ndarray:
    """RGB frame (H, W, 3) uint8 of ``scene``."""
    width = W.SIZE * CELL
    text_h = 150
    img = Image.new("RGB", (width if width > 420 else 420, width + text_h), (255, 255, 255))
    d = ImageDraw.Draw(img)
    font = ImageFont.load_default()
    for cell in range(W.N_CELLS):
        r, c = divmod(cell, W.SIZE)
        box = (c * CELL, r * CELL, (c + 1) * CELL - 1, (r + 1) * CELL - 1)
        d.rectangle(box, fill=(60, 60, 60) if W.WALL[cell] else (235, 235, 225),
                    outline=(200, 200, 200))
    for k, name in enumerate(W.OBJECTS):
        if k >= W.FIXED and scene.status[k - W.FIXED] != 0:
            continue
        r, c = divmod(int(scene.objects[k]), W.SIZE)
        box = (c * CELL + 4, r * CELL + 4, (c + 1) * CELL - 5, (r + 1) * CELL - 5)
        if k < W.FIXED:
            d.rectangle(box, fill=COLOURS[name])
        else:
            d.ellipse(box, fill=COLOURS[name])
        d.text((c * CELL + CELL // 2 - 3, r * CELL + CELL // 2 - 6), LETTERS[name], fill=(0, 0, 0),
               font=font)
    r, c = divmod(scene.pos, W.SIZE)
    cx, cy = c * CELL + CELL // 2, r * CELL + CELL // 2
    d.ellipse((cx - 13, cy - 13, cx + 13, cy + 13), fill=(30, 30, 30))
    dx, dy = _NOTCH[scene.dir]
    d.line((cx, cy, cx + dx * 17, cy + dy * 17), fill=(255, 80, 80), width=4)
    held = [W.OBJECTS[W.FIXED + j] for j in range(W.N_RESOURCES) if scene.status[j] == 1]
    in_bin = [W.OBJECTS[W.FIXED + j] for j in range(W.N_RESOURCES) if scene.status[j] == 2]
    lines = [
        f"step {scene.t}/{scene.horizon}  dfa state {scene.q}  "
        f"shortest {scene.shortest}",
        f"holding: {', '.join(held) or '-'}   bin: {', '.join(in_bin) or '-'}",
        *textwrap.wrap(f"formula: {scene.formula}", 66),
        *textwrap.wrap(f"runs as: {scene.run_formula}", 66),
    ]
    y = width + 6
    for line in lines[:9]:
        d.text((6, y), line, fill=(0, 0, 0), font=font)
        y += 15
    return np.asarray(img, dtype=np.uint8)


def text(scene: Scene) -> list[str]:
    """The scene's grid as text rows: ``#`` wall, ``.`` free, :data:`LETTERS` for objects
    (a resource only while it lies on its cell), the robot as :data:`ROBOT_TEXT`."""
    cells = ["#" if wall else "." for wall in W.WALL]
    for k, name in enumerate(W.OBJECTS):
        if k < W.FIXED or scene.status[k - W.FIXED] == 0:
            cells[int(scene.objects[k])] = LETTERS[name]
    cells[scene.pos] = ROBOT_TEXT[scene.dir]
    return ["".join(cells[r * W.SIZE : (r + 1) * W.SIZE]) for r in range(W.SIZE)]
