"""Every command that README.md, docs/*.md and STUDIES.md show in a code block runs as shown.

The commands are read from the documents themselves (fenced blocks, and indented blocks
after a blank line): a ``$ `` prompt marks a command and the lines after it its output;
in a block without prompts every line that starts as a command does (``onearm``,
``bash scripts/...``, ``.venv/bin/...``, ``printf``), quotes spanning lines joined. Each
code block is one test, run in a fresh folder as a newcomer's clone would be (``examples``
and ``bench`` beside it, ``my-pi.toml`` the copy of ``examples/pi.toml`` the docs ask for),
its commands in order, so that a later one reads what an earlier one made.

How each command is checked is decided by :data:`RULES`, the first whose pattern matches;
a documented command that no rule matches fails :func:`test_every_documented_command_has_a_rule`:

* ``run``: run as shown (``onearm`` is this interpreter's ``-m onearm``, ``bash scripts/run
  ARGS`` is ``onearm ARGS`` -- what scripts/run installs is tests/cli/test_scripts_run.py's
  -- and ``bash scripts/run`` alone the main job's four commands); it must exit with one of
  the rule's codes; a prompted command's documented output must be what it prints, line for line, up to
  the run folder's name, timings and file sizes.
* ``emulate``: a command for the real robot, run against the emulated Pi (``--emulate``).
* ``parse``: a server (it runs until Ctrl-C; tests/serve runs it) or a path on the Pi:
  its arguments are parsed by onearm's own parser (every flag known, every value valid)
  and, for ``train``, the settings validated.
* ``syntax``: ``bash scripts/test`` is the whole suite, of which this test is part:
  ``bash -n``.

Slow blocks (a few minutes of robot time or more) are marked ``slow``; they still run in CI.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ["README.md", *(f"docs/{p.name}" for p in sorted((ROOT / "docs").glob("*.md"))),
        "STUDIES.md"]
STARTS = ("onearm ", "bash scripts/", ".venv/bin/onearm ", ".venv/bin/python ", "printf ")
MAIN_JOB = "bash scripts/run"


@dataclass
class Command:
    text: str
    line: int
    output: list[str] = field(default_factory=list)


@dataclass
class Block:
    doc: str
    line: int
    commands: list[Command]

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"


def _code_blocks(text: str):
    """(first line number, lines) of each fenced and indented code block."""
    lines = text.splitlines()
    i = 0
    while i < len(lines):
        if lines[i].startswith("```"):
            j = i + 1
            while j < len(lines) and not lines[j].startswith("```"):
                j += 1
            yield i + 2, lines[i + 1:j]
            i = j + 1
        elif lines[i].startswith("    ") and lines[i].strip() and (i == 0 or not lines[i - 1].strip()):
            j = i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                j += 1
            yield i + 1, [ln[4:] for ln in lines[i:j]]
            i = j
        else:
            i += 1


def _complete(text: str) -> bool:
    try:
        shlex.split(text, comments=True)
        return True
    except ValueError:  # a quote that the next line closes
        return False


def blocks() -> list[Block]:
    out = []
    for doc in DOCS:
        for start, lines in _code_blocks((ROOT / doc).read_text()):
            prompted = any(ln.startswith("$ ") for ln in lines)
            cmds: list[Command] = []
            k = 0
            while k < len(lines):
                ln = lines[k]
                if prompted and ln.startswith("$ "):
                    cmds.append(Command(ln[2:].strip(), start + k))
                elif prompted and cmds and ln.strip():
                    cmds[-1].output.append(ln)
                elif not prompted and ln.strip().startswith(STARTS):
                    text, first = ln.strip(), k
                    while not _complete(text) and k + 1 < len(lines):
                        k += 1
                        text += "\n" + lines[k]
                    cmds.append(Command(text, start + first))
                k += 1
            if cmds:
                out.append(Block(doc, start, cmds))
    return out


def argv_of(text: str) -> list[str]:
    """The command's words, with the project's ways of calling onearm made one."""
    words = shlex.split(text.replace("\\\n", " "), comments=True)  # a shell's line continuation
    if words[:2] == ["bash", "scripts/run"]:
        return ["onearm", *words[2:]] if len(words) > 2 else [MAIN_JOB]
    if words[0] in (".venv/bin/onearm", ".venv/bin/python"):
        return [words[0].rsplit("/", 1)[1], *words[1:]]
    return words


@dataclass
class Rule:
    pattern: str
    how: str  # run, emulate, parse, syntax
    exits: tuple[int, ...] = (0,)
    extra: tuple[str, ...] = ()  # appended: a smaller size where the doc allows it
    slow: bool = False
    why: str = ""


#: The first rule whose pattern matches the command (its argv joined by spaces) decides.
RULES = [
    Rule(rf"^{MAIN_JOB}$", "run", slow=True),
    Rule(r"^bash scripts/test", "syntax", why="the whole suite, of which this test is part"),
    Rule(r"^printf ", "run"),
    Rule(r"^onearm check$", "run", exits=(0, 4), why="4 off a Raspberry Pi, saying so"),
    Rule(r"^onearm calibrate ", "emulate", why="the real robot's servos and IMU"),
    Rule(r"--serve |^onearm serve ", "parse",
         why="a server runs until Ctrl-C; tests/serve runs it"),
    Rule(r"^onearm train --resume /home/pi/", "parse", why="a run on the Pi's disk"),
    Rule(r"^onearm train --robot pi (?!.*--emulate)", "emulate", exits=(0, 3),
         extra=("--max-generations", "3"), slow=True, why="the real robot"),
    Rule(r"^onearm train --robot pi --emulate ", "run", exits=(0, 3),
         extra=("--max-generations", "3"), slow=True),
    Rule(r"^onearm sysid --record .*--robot pi (?!.*--emulate)", "emulate", slow=True,
         why="the real robot"),
    Rule(r"^onearm sysid ", "run", extra=("--evals", "8"), slow=True),
    Rule(r"^onearm train --robot sim --robot-config my-robot-sim\.toml ", "run", exits=(0, 3),
         extra=("--max-generations", "3"), slow=True, why="sysid's config, trained on"),
    Rule(r"--distance 12 ", "run", exits=(3,), slow=True),  # ends cannot_reach, as shown
    # the default build turns clockwise only: ends cannot_reach, naming its mirror, as shown
    Rule(r"^onearm train .*--task turn --turn 4 (?!.*--robot-config)", "run", exits=(3,),
         slow=True),
    Rule(r"^onearm (train|report|animate) ", "run"),
    Rule(r"^onearm reach ", "run", exits=(0, 3), slow=True),
    Rule(r"^python bench/estimator_error\.py ", "run", extra=("--strokes", "100", "--seeds", "0"),
         slow=True),  # 100 strokes through both robots, not 600: the same code
    Rule(r"^python (bench/|-c )", "run", slow=True),
]


def rule_of(argv: list[str]) -> Rule | None:
    text = " ".join(argv)
    return next((r for r in RULES if re.search(r.pattern, text)), None)


def _normalized(lines: list[str]) -> list[str]:
    subs = [(r"runs/crawl-\d{8}-\d{6}-\d+", "runs/crawl-RUN"), (r" in \d+(\.\d+)? s\b", " in T s"),
            (r"\(\d+(\.\d+)? MB\)", "(S MB)")]
    out = []
    for ln in lines:
        for a, b in subs:
            ln = re.sub(a, b, ln)
        if ln.strip():  # blank lines aside
            out.append(ln.rstrip())
    return out


def _run(argv: list[str], cwd: Path, timeout_s: float) -> subprocess.CompletedProcess:
    if argv[0] == "onearm":
        argv = [sys.executable, "-m", "onearm", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    env = {**os.environ, "COLUMNS": "100", "ONEARM_LOG": "error"}
    return subprocess.run(argv, cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=timeout_s)


def _main_job(cwd: Path, timeout_s: float) -> tuple[int, str]:
    """What ``bash scripts/run`` does after its set-up: train, report, animate, frames."""
    (cwd / "runs").mkdir(exist_ok=True)
    out = f"runs/crawl-20261213-185000-{os.getpid()}"
    (cwd / out).mkdir()
    text = ""
    for argv in (["train", "--robot", "sim", "--task", "crawl", "--out", out],
                 ["report", out], ["animate", out], ["animate", out, "--frames"]):
        p = _run(["onearm", *argv], cwd, timeout_s)
        assert p.returncode == 0, (argv, p.stderr)
        text += p.stdout
    return 0, text


def _parse(argv: list[str], cwd: Path) -> None:
    from onearm.cli import main as cli

    args, extra = cli.parser().parse_known_args(argv[1:])
    assert not extra, f"unknown arguments {extra}"
    if args.command == "train" and not args.resume:
        old = Path.cwd()
        os.chdir(cwd)
        try:
            cli._config_from_args(args).validate()
        finally:
            os.chdir(old)


def _fresh_clone(tmp_path: Path) -> Path:
    cwd = tmp_path / "onearm"
    cwd.mkdir()
    for name in ("examples", "bench", "scripts"):
        (cwd / name).symlink_to(ROOT / name)
    shutil.copy(ROOT / "pyproject.toml", cwd / "pyproject.toml")
    shutil.copy(ROOT / "examples" / "pi.toml", cwd / "my-pi.toml")  # "copy it and edit it"
    return cwd


#: What a sequence of documented commands, run from a fresh clone, left and printed:
#: (commands) -> (a copy of the folder after the last, its exit code, stdout, stderr). A
#: block that begins as another did (the same example in two documents, the main job in
#: two places) starts from that copy instead of running the same commands again: they are
#: seeded, so they would make the same records.
_DONE: dict[tuple[str, ...], tuple[Path, int, str, str]] = {}


def _check_block(block: Block, tmp_path: Path, done_dir: Path) -> None:
    cwd = _fresh_clone(tmp_path)
    timeout_s = 3600.0 if any(rule_of(argv_of(c.text)).slow for c in block.commands) else 600.0
    so_far: tuple[str, ...] = ()
    for cmd in block.commands:
        argv = argv_of(cmd.text)
        rule = rule_of(argv)
        where = f"{block.doc}:{cmd.line}: {cmd.text}"
        so_far += (" ".join(argv),)
        if rule.how == "syntax":
            p = subprocess.run(["bash", "-n", str(ROOT / argv[1])], capture_output=True, text=True,
                               timeout=60)
            assert p.returncode == 0, (where, p.stderr)
            continue
        if argv[0] == "printf":  # a file the next commands read, made by the shell
            p = subprocess.run(cmd.text, shell=True, cwd=cwd, capture_output=True, text=True,
                               timeout=60)
            assert p.returncode == 0, (where, p.stderr)
            continue
        if rule.how == "parse":
            _parse(argv, cwd)
            continue
        if rule.how == "emulate":
            if argv[1] == "calibrate":
                argv = [*argv, "--emulate", "--yes"]
            else:
                k = argv.index("pi") + 1
                argv = [*argv[:k], "--emulate", *argv[k:]]
        if so_far in _DONE:  # run by an earlier block: its folder and output
            copy, code, out, err = _DONE[so_far]
            shutil.rmtree(cwd)
            shutil.copytree(copy, cwd, symlinks=True)
        elif argv == [MAIN_JOB]:
            (code, out), err = _main_job(cwd, timeout_s), ""
        else:
            p = _run([*argv, *rule.extra], cwd, timeout_s)
            code, out, err = p.returncode, p.stdout, p.stderr
        if so_far not in _DONE:
            copy = done_dir / f"{len(_DONE)}"
            shutil.copytree(cwd, copy, symlinks=True)
            _DONE[so_far] = copy, code, out, err
        if argv != [MAIN_JOB]:
            assert code in rule.exits, (where, code, err[-2000:])
            assert "Traceback" not in err, (where, err[-2000:])
        if cmd.output:  # the documented output, as printed
            shown = _normalized(cmd.output)
            got = _normalized(out.splitlines())
            assert got == shown, (where, "\n".join(got))


BLOCKS = blocks()


def test_the_documents_show_the_commands_this_test_runs():
    """The reader finds the commands (it cannot pass by finding none)."""
    texts = [c.text for b in BLOCKS for c in b.commands]
    assert len(texts) >= 20 and MAIN_JOB in texts
    assert any(t.startswith("onearm train --hidden 2 --lr 0.8") for t in texts)
    assert any(b.doc == "STUDIES.md" for b in BLOCKS)


def test_every_documented_command_has_a_rule():
    missing = [f"{b.doc}:{c.line}: {c.text}" for b in BLOCKS for c in b.commands
               if rule_of(argv_of(c.text)) is None]
    assert not missing, "documented commands with no rule in RULES:\n" + "\n".join(missing)


@pytest.fixture(scope="session")
def done_dir(tmp_path_factory) -> Path:
    """Where the folders of the documented commands already run are kept (see _DONE)."""
    return tmp_path_factory.mktemp("docs-done")


@pytest.mark.parametrize("block", [
    pytest.param(b, id=b.id, marks=[pytest.mark.slow] if any(
        (rule_of(argv_of(c.text)) or RULES[0]).slow for c in b.commands) else [])
    for b in BLOCKS])
def test_the_documented_commands_run(block, tmp_path, done_dir):
    if any(rule_of(argv_of(c.text)) is None for c in block.commands):
        pytest.fail("a command without a rule: see test_every_documented_command_has_a_rule")
    needs_sim = any(rule_of(argv_of(c.text)).how in ("run", "emulate")
                    and not c.text.startswith(("printf", "bash scripts/test"))
                    and "check" not in c.text for c in block.commands)
    if needs_sim:
        pytest.importorskip("mujoco", reason="the documented commands need onearm[sim]")
        pytest.importorskip("matplotlib", reason="the documented commands need onearm[plots]")
    _check_block(block, tmp_path, done_dir)
