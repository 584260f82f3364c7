"""Mutation testing of the modules every result rests on (``nox -s mutation``), with mutmut 3.

mutmut expects one package with its code in ``src/`` and its tests in ``tests/``. This monorepo has
three, so each module is tested in its own workspace ``build/mutation/<module>/``: a copy of its
package's ``src/``, a copy of ``tests/``, and a ``pyproject.toml`` whose ``[tool.mutmut]`` names
that one file and the fast tests that concern it. mutmut then runs those tests once per mutant
(only the tests that reach the mutated function), one worker unless ``--children N``, so a
module takes minutes, not the whole suite per mutant.

A mutant survives when no fast test fails. Some survivors cannot be killed because they do not
change behaviour (equivalent mutants); each is listed in ``tests/mutation-equivalent.toml`` with a
one-line reason and the exact line the mutant adds (``change``: ``mutmut show`` prints it), and
left out of the score while the mutant of that name still adds that line. The score of a module is
``killed / (mutants - listed equivalents)``; the target is 90% per module.

Usage::

    python scripts/mutation.py                     # every module of TARGETS
    python scripts/mutation.py agent.curriculum    # some of them
    python scripts/mutation.py --list              # the modules and their tests
    python scripts/mutation.py datagen.automaton --resume   # go on after an interruption

``--resume`` keeps a module's workspace when its source, its tests and its mutmut configuration
are byte for byte those of the interrupted run (a fingerprint file says so) and tests only the
mutants that have no verdict yet; mutmut writes each verdict as it lands, so a run stopped at any
point loses only the mutants in flight. Anything changed, and it starts over.

``--retest-survivors`` is for after writing tests against a finished run's survivors: when the
module's package source is byte for byte the workspace's copy, it brings in the current tests and
configuration and tests again every mutant that was not killed, keeping the kills. That is sound
when tests were added or made stricter (a kill stays a kill), not when a test was weakened or
removed: then run the module from the start.
"""

from __future__ import annotations

import argparse
import fnmatch
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parent.parent
WORK = ROOT / "build" / "mutation"
EQUIVALENTS = ROOT / "tests" / "mutation-equivalent.toml"
TARGET_SCORE = 0.9
DATAGEN, ENVS, AGENT = "packages/ltl-datagen/src", "packages/ltl-envs/src", "packages/ltl-agent/src"

#: mutmut exit codes (mutmut/stats.py) counted as a kill: a failing test, an internal pytest
#: error, a timeout (the mutant made the tests hang, which a reviewer would notice too), or a
#: crash of the test process (-11, SIGSEGV: e.g. a mutant that hands numpy an out-of-range index
#: through a C extension).
KILLED = {1, 3, 24, -24, 36, 152, 255, -11}


@dataclass(frozen=True)
class Target:
    """One module under mutation: where it lives, the fast tests that check it, and (optionally)
    which of its functions to mutate, as mutmut's mangled names (``x_<function>``)."""

    src: str
    module: str  # path inside src/, e.g. "ltl_datagen/counting.py"
    tests: tuple[str, ...]
    functions: tuple[str, ...] = ()
    note: str = ""
    extra_pytest: tuple[str, ...] = field(default=())

    @property
    def dotted(self) -> str:
        return self.module.removesuffix(".py").replace("/", ".")

    def patterns(self) -> list[str]:
        names = self.functions or ("*",)
        return [f"{self.dotted}.{f}__mutmut_*" for f in names]


TARGETS: dict[str, Target] = {
    "datagen.counting": Target(DATAGEN, "ltl_datagen/counting.py", (
        "tests/datagen/test_counting.py", "tests/datagen/test_hardness.py")),
    "datagen.bitparallel": Target(DATAGEN, "ltl_datagen/bitparallel.py", (
        "tests/datagen/test_bitparallel.py", "tests/datagen/test_hardness.py")),
    "datagen.mutation": Target(DATAGEN, "ltl_datagen/mutation.py", (
        "tests/datagen/test_mutation.py",)),
    "datagen.hardness": Target(DATAGEN, "ltl_datagen/hardness.py", (
        "tests/datagen/test_hardness.py", "tests/datagen/test_mutation.py")),
    "datagen.automaton": Target(DATAGEN, "ltl_datagen/automaton.py", (
        "tests/datagen/test_automaton.py",)),
    "datagen.generate": Target(DATAGEN, "ltl_datagen/generate.py", (
        "tests/datagen/test_split_rules.py",), functions=("x_run_task", "x_generate_split"),
        note="the split exclusions: run_task and generate_split only, by the focused fast tests "
             "(test_generate.py's end-to-end corpora cost minutes a mutant)"),
    "envs.rewards": Target(ENVS, "ltl_envs/rewards.py", (
        "tests/envs/test_rewards.py", "tests/envs/test_symbol.py")),
    "envs.vector": Target(ENVS, "ltl_envs/vector.py", (
        "tests/envs/test_symbol.py", "tests/envs/test_craft.py",
        "tests/envs/test_commuted_operands.py", "tests/envs/test_clock.py",
        "tests/envs/test_progressed_view.py"),
        functions=("xǁ*ǁstep",),
        note="the vector env's step only"),
    "envs.craft.closer": Target(ENVS, "ltl_envs/craft/closer.py", (
        "tests/envs/test_rewards.py",
        "tests/envs/test_craft.py::test_closer_until_rewrites_exactly_the_positive_occurrences",
        "tests/envs/test_craft.py::test_closer_until_refuses_operators_without_polarity")),
    "envs.craft.planner": Target(ENVS, "ltl_envs/craft/planner.py", (
        "tests/envs/test_planner.py", "tests/envs/test_solvability.py",
        "tests/envs/test_craft.py")),
    "envs.solvability": Target(ENVS, "ltl_envs/solvability.py", (
        "tests/envs/test_solvability.py", "tests/envs/test_craft.py",
        "tests/datagen/test_generate.py")),
    "agent.curriculum": Target(AGENT, "ltl_agent/curriculum.py", (
        "tests/agent/test_agent_units.py",)),
    "agent.metrics": Target(AGENT, "ltl_agent/metrics.py", (
        "tests/agent/test_agent_units.py",)),
    "agent.evaluate": Target(AGENT, "ltl_agent/evaluate.py", (
        "tests/agent/test_agent_units.py",), functions=("x_wilson_interval", "x_evaluate_split"),
        note="the evaluation metrics: success, Wilson interval, mean steps, optimality gap"),
    "agent.train": Target(AGENT, "ltl_agent/train.py", (
        "tests/agent/test_agent_units.py",), functions=("x_gae", "x_rollout_and_loss", "x_lr_at"),
        note="the A2C/GAE loss and the learning-rate schedule"),
    "agent.checkpoint": Target(AGENT, "ltl_agent/checkpoint.py", (
        "tests/agent/test_agent_units.py",
        "tests/agent/test_agent_training.py::test_a_run_trains_in_one_process_at_a_time")),
}

#: Modules left out of the default run (run them by name). None: the slowest, the automaton
#: (989 mutants), takes about an hour on one worker.
DEFAULT_SKIP: tuple[str, ...] = ()


def load_equivalents() -> dict[str, dict[str, str]]:
    """``{module: {mutant name: its changed line}}`` from the reviewed list.

    The changed line is kept because mutmut numbers a function's mutants in order: an edit to the
    function renumbers them, and the name of a reviewed equivalent can then belong to another
    mutant, which must not be excused by the old review (:func:`run_one` compares the lines).
    """
    data = tomllib.loads(EQUIVALENTS.read_text(encoding="utf-8")) if EQUIVALENTS.exists() else {}
    out: dict[str, dict[str, str]] = {}
    for e in data.get("equivalent", []):
        for key in ("reason", "change"):
            if not e.get(key, "").strip():
                raise SystemExit(f"{EQUIVALENTS}: {e.get('mutant')} has no {key}; give one line")
        out.setdefault(e["module"], {})[e["mutant"]] = e["change"].strip()
    return out


def _toml_list(items: list[str] | tuple[str, ...]) -> str:
    return "[" + ", ".join(json.dumps(i) for i in items) + "]"


_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc")


def _files(folder: Path, pattern: str = "*.py") -> list[Path]:
    """The files under ``folder`` (relative to it, sorted), bytecode caches left out."""
    return sorted(f.relative_to(folder) for f in folder.rglob(pattern)
                  if f.is_file() and "__pycache__" not in f.parts)


def meta_file(ws: Path, t: Target) -> Path:
    """mutmut's record of the target's verdicts in a workspace."""
    return ws / "mutants" / "src" / (t.module + ".meta")


def fingerprint(t: Target) -> str:
    """SHA-256 over what a module's verdicts depend on: its package source, the tests, this
    script (which writes the mutmut configuration) and the pytest configuration. Not the list of
    reviewed equivalents, which no test reads: reviewing a finished run's survivors must not
    make ``--resume`` start it over."""
    h = hashlib.sha256()
    package = ROOT / t.src / t.module.split("/")[0]
    files = [package / f for f in _files(package)] + [ROOT / "tests" / f
                                                       for f in _files(ROOT / "tests", "*")
                                                       if ROOT / "tests" / f != EQUIVALENTS]
    for f in [*files, Path(__file__).resolve(), ROOT / "pyproject.toml"]:
        h.update(str(f.relative_to(ROOT)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def resumable(name: str, t: Target) -> bool:
    """Whether ``build/mutation/<name>`` holds an interrupted run of exactly this code."""
    ws = WORK / name
    stamp = ws / "fingerprint"
    return (stamp.exists() and meta_file(ws, t).exists()
            and stamp.read_text().strip() == fingerprint(t))


def same_source(name: str, t: Target) -> bool:
    """Whether the workspace's copy of the module's package equals the package now."""
    top = t.module.split("/")[0]
    here, there = ROOT / t.src / top, WORK / name / "src" / top
    mine = _files(here)
    return mine == _files(there) and all((here / f).read_bytes() == (there / f).read_bytes()
                                         for f in mine)


def install_tests(ws: Path, t: Target) -> Path:
    """The current tests, mutmut and pytest configuration and fingerprint in a workspace (an
    existing one keeps its verdicts)."""
    shutil.rmtree(ws / "tests", ignore_errors=True)
    shutil.copytree(ROOT / "tests", ws / "tests", ignore=_IGNORE)
    _write_config(ws, t)
    (ws / "fingerprint").write_text(fingerprint(t) + "\n")
    return ws


def prepare(name: str, t: Target) -> Path:
    """A fresh workspace for one module (src copy, tests copy, mutmut and pytest config)."""
    ws = WORK / name
    shutil.rmtree(ws, ignore_errors=True)
    ws.mkdir(parents=True)
    top = t.module.split("/")[0]
    shutil.copytree(ROOT / t.src / top, ws / "src" / top, ignore=_IGNORE)
    return install_tests(ws, t)


def _write_config(ws: Path, t: Target) -> None:
    """The workspace's ``pyproject.toml``: mutmut's settings for this target, pytest's markers."""
    top = t.module.split("/")[0]
    pytest_cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["pytest"]
    ini = pytest_cfg["ini_options"]
    (ws / "pyproject.toml").write_text(
        "[tool.mutmut]\n"
        f"source_paths = {_toml_list([f'src/{top}'])}\n"
        f"only_mutate = {_toml_list([f'src/{t.module}'])}\n"
        f"pytest_add_cli_args_test_selection = {_toml_list(t.tests)}\n"
        f"pytest_add_cli_args = {_toml_list(['-m', 'not slow', '-p', 'no:cacheprovider', *t.extra_pytest])}\n"  # noqa: E501
        "process_isolation = \"forkserver\"\n"
        "use_git_change_detection = false\n\n"
        "[tool.pytest.ini_options]\n"
        f"markers = {_toml_list(ini.get('markers', []))}\n"
        f"filterwarnings = {_toml_list(ini.get('filterwarnings', []))}\n"
        "addopts = \"--strict-markers\"\n",
        encoding="utf-8",
    )


def results(ws: Path, t: Target) -> dict[str, int | None]:
    """Exit code per mutant of the target's functions, from mutmut's ``.meta`` file."""
    codes = json.loads(meta_file(ws, t).read_text())["exit_code_by_key"]
    pats = t.patterns()
    return {k: v for k, v in codes.items() if any(fnmatch.fnmatchcase(k, p) for p in pats)}


def diff_lines(ws: Path, mutant: str) -> list[str]:
    """The removed and added lines of the mutant's diff (``mutmut show``), headers left out."""
    out = subprocess.run([sys.executable, "-m", "mutmut", "show", mutant], cwd=ws,
                         capture_output=True, text=True).stdout
    return [x for x in out.splitlines() if x.startswith(("+", "-"))
            and not x.startswith(("+++", "---"))]


def show(ws: Path, mutant: str) -> str:
    """The mutant's diff, without its header lines, indented for the report."""
    return "\n".join("        " + x for x in diff_lines(ws, mutant)[:6])


def changed_line(ws: Path, mutant: str) -> str:
    """The first line the mutant adds, stripped (the ``change`` of a listed equivalent)."""
    added = [x[1:].strip() for x in diff_lines(ws, mutant) if x.startswith("+")]
    return added[0] if added else ""


def run_one(
    name: str, t: Target, equivalents: dict[str, str], verbose: bool, children: int = 1,
    resume: bool = False, retest: bool = False,
) -> dict:
    start = time.perf_counter()
    todo: list[str] = t.patterns()
    ws = WORK / name
    if resume and resumable(name, t):
        todo = sorted(k for k, v in results(ws, t).items() if v is None)
        print(f"{name}: resuming, {len(todo)} mutant(s) without a verdict", flush=True)
    elif retest and meta_file(ws, t).exists() and same_source(name, t):
        install_tests(ws, t)
        todo = sorted(k for k, v in results(ws, t).items() if v not in KILLED)
        print(f"{name}: same source, current tests: {len(todo)} mutant(s) not killed, tested "
              "again (kills kept)", flush=True)
    else:
        if resume or retest:
            print(f"{name}: no workspace of this source to go on with; from the start",
                  flush=True)
        ws = prepare(name, t)
    proc = None
    if todo:
        cmd = [str(Path(sys.executable).with_name("mutmut")), "run", "--max-children",
               str(children), *todo]
        # no disk cache: one mutant's DFAs and map pools must not be served to the next
        # (tests/conftest)
        env = dict(os.environ, LTL_DFA_CACHE="off")
        proc = subprocess.run(cmd, cwd=ws, capture_output=True, text=True, env=env)
        with (ws / "mutmut-run.log").open("a", encoding="utf-8") as log:
            log.write(proc.stdout + proc.stderr)
    seconds = time.perf_counter() - start
    if not meta_file(ws, t).exists():
        out = "" if proc is None else proc.stdout + proc.stderr
        tail = "\n".join(out.splitlines()[-15:])
        code = "none" if proc is None else proc.returncode
        return {"module": name, "error": f"mutmut run failed (exit {code}):\n{tail}",
                "seconds": seconds}
    codes = results(ws, t)
    killed = sorted(k for k, v in codes.items() if v in KILLED)
    alive = sorted(k for k, v in codes.items() if v not in KILLED)
    listed = {k: changed_line(ws, k) for k in alive if k in equivalents}
    moved = sorted(k for k, line in listed.items() if line != equivalents[k])
    equivalent = set(listed) - set(moved)
    survivors = [k for k in alive if k not in equivalent]
    stale = sorted(set(equivalents) - set(alive))
    scored = len(codes) - len(equivalent)
    score = len(killed) / scored if scored else 1.0
    print(f"{name:<20} {len(killed):>4} killed / {scored:>4} scored = {score:6.1%}   "
          f"({len(codes)} mutants, {len(equivalent)} equivalent, {len(survivors)} surviving) "
          f"in {seconds:.0f} s", flush=True)
    for k in survivors:
        status = {0: "survived", None: "not checked", 33: "no tests", 5: "no tests"}.get(
            codes[k], f"exit {codes[k]}")
        print(f"    surviving: {k} ({status})")
        if verbose:
            print(show(ws, k))
    for k in moved:
        print(f"    listed as equivalent for another change (renumbered after an edit): {k} is "
              f"now `{listed[k]}`, not `{equivalents[k]}`; review {EQUIVALENTS.name}")
    for k in stale:
        print(f"    listed as equivalent but not surviving now (killed, or renumbered after an "
              f"edit): {k}; review {EQUIVALENTS.name}")
    return {"module": name, "mutants": len(codes), "killed": len(killed),
            "equivalent": len(equivalent), "surviving": survivors, "score": score,
            "seconds": round(seconds, 1), "stale": stale, "moved": moved}


def _positive(text: str) -> int:
    """argparse type: an integer of at least 1 (mutmut's --max-children)."""
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of at least 1, not {text!r}")
    return n


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    skipped = f" but {', '.join(DEFAULT_SKIP)}" if DEFAULT_SKIP else ""
    p.add_argument("modules", nargs="*", help=f"default: every module{skipped}")
    p.add_argument("--all", action="store_true", help="every module, those being edited too")
    p.add_argument("--list", action="store_true", help="print the modules and their tests")
    p.add_argument("--diff", action="store_true", help="print each survivor's diff")
    p.add_argument("--json", type=Path, help="also write the summary here")
    p.add_argument("--children", type=_positive, default=1,
                   help="mutants tested at once (mutmut --max-children; default 1: the scores "
                        "do not depend on it, the wall time does)")
    p.add_argument("--resume", action="store_true",
                   help="go on with an interrupted run of the same code (see above)")
    p.add_argument("--retest-survivors", action="store_true",
                   help="same source, tests added: test only the mutants not killed (see above)")
    args = p.parse_args(argv)
    if args.list:
        for n, t in TARGETS.items():
            skip = " (not by default)" if n in DEFAULT_SKIP else ""
            print(f"{n:<20} {t.src}/{t.module}{skip}\n    tests: {' '.join(t.tests)}"
                  + (f"\n    {t.note}" if t.note else ""))
        return 0
    unknown = [m for m in args.modules if m not in TARGETS]
    if unknown:
        p.error(f"unknown module(s) {unknown}; choose from {list(TARGETS)}")
    names = args.modules or [n for n in TARGETS if args.all or n not in DEFAULT_SKIP]
    equivalents = load_equivalents()
    summary, t0 = [], time.perf_counter()
    for n in names:
        summary.append(run_one(n, TARGETS[n], equivalents.get(n, {}), args.diff, args.children,
                               args.resume, args.retest_survivors))
        if "error" in summary[-1]:
            print(f"{n}: {summary[-1]['error']}", flush=True)
    total = time.perf_counter() - t0
    print(f"total {total / 60:.1f} min for {len(names)} module(s); workspaces in "
          f"{WORK.relative_to(ROOT)}/ (mutmut show <mutant> there for a diff)")
    if args.json:
        args.json.write_text(json.dumps({"seconds": round(total), "modules": summary}, indent=1))
    low = [s["module"] for s in summary if "error" in s or s["score"] < TARGET_SCORE]
    if low:
        print(f"below {TARGET_SCORE:.0%} (or failed): {', '.join(low)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
