"""The layering docs/architecture.md describes: what each package may import, no cycles."""

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "src" / "onearm"

#: package -> the onearm packages it may import (docs/architecture.md). Top-level modules
#: count as packages of their own name.
ALLOWED = {
    "errors": set(), "stopping": set(), "servo_spec": set(), "choices": set(),
    "angles": {"errors"},
    "records": {"onearm", "errors", "stopping"},  # onearm: the version in config.json
    "sensing": {"errors"},
    "robots": {"errors", "servo_spec", "sensing"},  # the stroke driver estimates each stroke
    "robots.sim": {"errors", "records", "robots", "servo_spec", "sensing"},  # records: sysid
    "hardware": {"errors", "servo_spec", "sensing", "records"},  # records: calibration's write
    "robots.pi": {"errors", "config", "hardware", "robots", "servo_spec",
                  "sensing", "robots.sim"},  # robots.sim: only the emulation, which imports MuJoCo
    "learner": {"errors", "onearm", "angles", "config", "factory", "records", "robots",
                "tasks"},
    "config": {"errors", "angles", "choices"},
    "tasks": {"errors", "angles", "choices", "config", "robots"},
    "factory": {"errors", "angles", "config", "robots", "robots.sim", "robots.pi", "tasks"},
    "studies": {"errors", "angles", "config", "learner", "records"},
    "reports": {"errors", "records", "tasks"},  # the confirmation's bounds, the streak
    "serve": {"errors", "records", "reports"},
    # the control reuses onearm's exploration; the confirmation's bounds are the tasks'
    "baselines": {"errors", "robots", "learner", "tasks"},
    "reach": {"errors", "config", "factory", "learner", "records", "reports", "robots"},
    "env": {"onearm", "errors", "robots", "robots.sim", "sensing"},
    "cli": {"onearm", "errors", "stopping", "config", "factory", "hardware", "learner",
            "reach", "records", "reports", "robots.pi", "robots.sim", "serve", "studies"},
    "__main__": {"cli"},
    "onearm": set(),
}


def _package(module: str) -> str:
    parts = module.split(".")[1:]
    if not parts:
        return "onearm"
    if parts[0] == "robots" and len(parts) > 1 and parts[1] in ("sim", "pi"):
        return "robots." + parts[1]
    return parts[0]


def _imports(path: Path, top_level_only: bool):
    tree = ast.parse(path.read_text())
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("onearm"):
            yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("onearm"))


def _modules():
    for f in SRC.rglob("*.py"):
        name = ".".join(("onearm",) + f.relative_to(SRC).with_suffix("").parts)
        yield name.removesuffix(".__init__"), f


def test_each_package_imports_only_what_it_may():
    bad = []
    for name, f in _modules():
        src = _package(name)
        for m in _imports(f, top_level_only=False):
            dst = _package(m)
            if dst != src and dst not in ALLOWED[src]:
                bad.append(f"{name} imports {m}")
    assert not bad, bad


def test_each_allowed_import_is_made():
    """ALLOWED (and so docs/architecture.md's table) names no import that is not there."""
    made = {src: set() for src in ALLOWED}
    for name, f in _modules():
        made[_package(name)] |= {_package(m) for m in _imports(f, top_level_only=False)}
    stale = sorted(f"{src} -> {dst}" for src, allowed in ALLOWED.items()
                   for dst in allowed - made[src])
    assert not stale, stale


def test_no_import_cycles_between_modules():
    mods = dict(_modules())
    graph = {n: {m for m in _imports(f, top_level_only=True) if m in mods and m != n}
             for n, f in mods.items()}
    done, stack = set(), []

    def visit(n):
        if n in stack:
            raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(n):] + [n]))
        if n in done:
            return
        stack.append(n)
        for m in graph[n]:
            visit(m)
        stack.pop()
        done.add(n)

    for n in graph:
        visit(n)


def test_no_two_packages_may_import_each_other():
    mutual = sorted((a, b) for a in ALLOWED for b in ALLOWED[a]
                    if a < b and a in ALLOWED.get(b, ()))
    assert not mutual, mutual
