"""The package's imports follow its layers: no import cycle between modules, no module importing
from a layer above its own (read from the source with ``ast``, function-level and
``TYPE_CHECKING`` imports included: a lazy import is a dependency too)."""

from __future__ import annotations

import ast
from pathlib import Path

import isstrack_pin

ROOT = Path(isstrack_pin.__file__).parent

#: The layers, bottom first: a module may import from its own layer and the ones before it.
#: The package's ``__init__`` (the public face) may import from any layer.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("exceptions", "_validation", "_version", "_extras", "interrupts"),
    ("kernels",),
    ("models",),
    ("geometry",),
    ("trajectories",),
    ("control",),
    ("plants",),
    ("simulation",),
    ("studies",),
    ("plots",),
    ("visualization",),
    ("cli",),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in ROOT.rglob("*.py")}


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The package modules ``name`` imports (absolute names without ``isstrack_pin.``)."""
    is_pkg = path.name == "__init__.py"
    base = name.split(".") if name else []
    if not is_pkg:
        base = base[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                stem = base[: len(base) - (node.level - 1)] if node.level > 1 else base
                target = ".".join([*stem, *(node.module.split(".") if node.module else [])])
            elif node.module and node.module.split(".")[0] == "isstrack_pin":
                target = node.module.partition(".")[2]
            else:
                continue
            for alias in node.names:  # ``from . import module`` imports the module
                sub = f"{target}.{alias.name}".strip(".")
                found.add(sub if sub in known else target)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "isstrack_pin":
                    found.add(alias.name.partition(".")[2])
    found.discard(name)
    return {m for m in found if m in known or m == ""}


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def layer(name: str) -> int:
    return RANK[name.split(".")[0]]


def test_every_module_is_in_a_layer():
    missing = sorted({m.split(".")[0] for m in modules() if m} - set(RANK))
    assert not missing, f"top-level modules or packages without a layer: {missing}"


def test_no_module_imports_from_a_layer_above_its_own():
    upward = []
    for name, deps in graph().items():
        if not name:  # the public face
            continue
        for dep in deps:
            if dep == "" or layer(dep) > layer(name):
                upward.append(f"{name} -> {dep or 'isstrack_pin'}")
    assert not upward, "upward imports:\n" + "\n".join(sorted(upward))


def test_no_import_cycles():
    g = graph()
    g.pop("", None)
    for deps in g.values():
        deps.discard("")
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_checker_sees_an_upward_import_and_a_cycle(tmp_path):
    """The checker itself bites: a fake package with an upward import and a cycle."""
    pkg = tmp_path / "isstrack_pin"
    (pkg / "models").mkdir(parents=True)
    (pkg / "cli").mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "models" / "__init__.py").write_text("")
    (pkg / "cli" / "__init__.py").write_text("")
    (pkg / "models" / "a.py").write_text("from ..cli import b\nfrom . import c\n")
    (pkg / "models" / "c.py").write_text("def f():\n    from .a import x\n")
    (pkg / "cli" / "b.py").write_text("")
    known = {"", "models", "models.a", "models.c", "cli", "cli.b"}
    a = imports_of("models.a", pkg / "models" / "a.py", known)
    c = imports_of("models.c", pkg / "models" / "c.py", known)
    assert a == {"cli.b", "models.c"} and c == {"models.a"}
    assert layer("cli.b") > layer("models.a")
