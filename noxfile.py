"""Developer sessions: `nox -s tests` (every test of every package), `lint`, `bench`, `demo`."""

from __future__ import annotations

import shutil

import nox

nox.options.sessions = ["tests", "lint"]
nox.options.reuse_existing_virtualenvs = True

PACKAGES = ["packages/ltl-datagen", "packages/ltl-envs", "packages/ltl-agent"]
# The CPU build of torch that this workplace keeps on disk; the packages accept a wider range.
TORCH = "torch==2.13.0"
# stable-baselines3 (gymnasium 1.x from 2.4; 2.9.2 tested): tests/envs/test_rl_libraries.py and
# scripts/sb3_baseline.py, not a dependency of the packages. tensorboard: ltl-agent's optional
# extra, so tests/agent/test_agent_tensorboard.py runs instead of skipping.
TEST_DEPS = ["pytest>=8", "scipy", "psutil", "dask[distributed]>=2024.1", "ltlf2dfa>=2.0",
             "stable-baselines3>=2.4", "tensorboard>=2.14"]


def _install(session: nox.Session) -> None:
    session.install(TORCH)
    session.install(*[f"-e{p}" for p in PACKAGES])


@nox.session(python="3.11")
def tests(session: nox.Session) -> None:
    """Every test, slow ones included (the MONA cross-check needs Debian's `mona`)."""
    _install(session)
    session.install(*TEST_DEPS)
    session.run("pytest", *(session.posargs or ["tests"]))


@nox.session(python="3.11")
def lint(session: nox.Session) -> None:
    session.install("ruff>=0.6")
    session.run("ruff", "check", "packages", "tests", "benchmarks", "scripts", "noxfile.py")


@nox.session(python="3.11")
def bench(session: nox.Session) -> None:
    """Speed and memory figures, one JSON line per benchmark."""
    _install(session)
    session.install("psutil")
    for script in ("bench_datagen.py", "bench_corpus.py", "bench_envs.py", "bench_agent.py"):
        session.run("python", f"benchmarks/{script}", *session.posargs)


@nox.session(python="3.11")
def demo(session: nox.Session) -> None:
    """The main job end to end on a small scale: corpus -> stats -> short training -> eval."""
    _install(session)
    session.run("ltl-datagen", "make", "--n", "1000", "--n-test", "200", "-j", "2",
                "-o", "demo/symbol.parquet", "--force")
    session.run("ltl-datagen", "stats", "demo/symbol.parquet")
    shutil.rmtree("demo/ours", ignore_errors=True)  # a new run needs a new or empty --out
    session.run("ltl-agent", "train", "demo/symbol.parquet", "--out", "demo/ours",
                "--total-env-steps", "5e5", "--no-progress")
    session.run("ltl-agent", "eval", "demo/ours", "demo/symbol.parquet")


@nox.session(python="3.11")
def mutation(session: nox.Session) -> None:
    """Mutation testing (mutmut) of the modules results rest on; prints each module's score and
    its surviving mutants. Args go to scripts/mutation.py (e.g. `-- agent.curriculum --diff`)."""
    _install(session)
    session.install(*TEST_DEPS, "mutmut==3.8.1")
    session.run("python", "scripts/mutation.py", *session.posargs)


@nox.session(name="paper-symbol", python="3.11")
def paper_symbol(session: nox.Session) -> None:
    """README's Symbol results: corpora, every run, evaluation, the table; re-run to continue
    where it stopped (args go to scripts/paper.py, e.g. `-- --hours 2`)."""
    _install(session)
    session.install("tensorboard")
    session.run("python", "scripts/paper.py", "symbol", *session.posargs)


@nox.session(name="paper-craft", python="3.11")
def paper_craft(session: nox.Session) -> None:
    """README's Craft results, as paper-symbol (args go to scripts/paper.py)."""
    _install(session)
    session.install("tensorboard")
    session.run("python", "scripts/paper.py", "craft", *session.posargs)
