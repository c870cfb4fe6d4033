"""The package's floors, read with import-linter (grimp): circles, climbs, big rooms, a walk.

    python benchmarks/layers.py            # the figures
    python benchmarks/layers.py --check    # the contracts alone (exit code 1 when one is broken)

The floors are the layers contract in ``pyproject.toml`` (``[tool.importlinter]``), top
floor first: a module may import what is on its own floor (the same package) or below,
never above. ``nodes/``, ``messages/``, ``scenes/`` and ``launch/`` are mapped into the
package by ``package-dir``, which an editable install does not lay out on disk, so the
graph is read from a tree of links laid out as an installed wheel would be (a package
without an ``__init__.py`` gets an empty one there).

Printed: the import circles (strongly connected groups of modules), every import that
runs back up a floor (file:line), the largest modules and functions, the imports of
ctroad modules made inside functions, and a walk from the parameters a run is built
from (``Session`` and ``ctroad.session.parameters``) to the goal functions: every
definition on a chain of references between the two, the rooms (modules) it enters and
the references in it that climb to a higher floor.
"""
from __future__ import annotations

import argparse
import ast
import os
import sys
import tempfile
import tomllib
from collections import defaultdict, deque
from pathlib import Path

import grimp

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = "ctroad"
#: The walk: from where the parameters enter, to the goal functions.
WALK_FROM = ("ctroad.session.session:Session.__init__", "ctroad.session.parameters:node_world")
WALK_TO = "goal_functions"
#: Functions this long or longer are listed.
LONG_FUNCTION = 80


def config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def link_tree(dest: Path) -> dict[str, Path]:
    """Lay the package out under `dest` as installed (links to the sources), following
    ``package-dir``. Returns module name -> its source file."""
    mapping = config()["tool"]["setuptools"]["package-dir"]
    files: dict[str, Path] = {}
    for name, folder in sorted(mapping.items()):   # parents before their mapped children
        src = ROOT / folder
        for here, dirs, names in os.walk(src):
            # A folder of modules is a package (planning/ has no __init__.py: a namespace package).
            dirs[:] = [d for d in dirs if d != "__pycache__" and any(f.endswith(".py") for f in os.listdir(Path(here) / d))]
            rel = Path(here).relative_to(src)
            package = ".".join((name, *rel.parts))
            out = dest.joinpath(*package.split("."))
            out.mkdir(parents=True, exist_ok=True)
            if not (out / "__init__.py").exists():
                (out / "__init__.py").write_text("")
            for f in names:
                if f.endswith(".py"):
                    target = out / f
                    if target.exists():
                        target.unlink()
                    target.symlink_to(Path(here) / f)
                    module = package if f == "__init__.py" else f"{package}.{f[:-3]}"
                    files[module] = Path(here) / f
    return files


def floors() -> list[list[str]]:
    """The layers contract's floors, top first, as module names."""
    contract = next(c for c in config()["tool"]["importlinter"]["contracts"] if c["type"] == "layers")
    container = contract["containers"][0]
    return [[f"{container}.{m.strip()}" for m in layer.replace(":", "|").split("|")] for layer in contract["layers"]]


def floor_of(module: str, levels: list[list[str]]) -> int | None:
    for i, floor in enumerate(levels):
        if any(module == m or module.startswith(m + ".") for m in floor):
            return i
    return None


def circles(graph: grimp.ImportGraph) -> list[list[str]]:
    """Strongly connected groups of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.find_modules_directly_imported_by(v)):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                on.discard(w)
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    sys.setrecursionlimit(10_000)
    for v in sorted(graph.modules):
        if v not in index:
            visit(v)
    return sorted(found)


def climbs(graph: grimp.ImportGraph, levels: list[list[str]]) -> list[str]:
    """Every import from a floor to a higher one, as 'importer:line -> imported'."""
    out = []
    for importer in sorted(graph.modules):
        here = floor_of(importer, levels)
        for imported in sorted(graph.find_modules_directly_imported_by(importer)):
            there = floor_of(imported, levels)
            if here is not None and there is not None and there < here:
                lines = sorted(d["line_number"] for d in graph.get_import_details(importer=importer,
                                                                                   imported=imported))
                out.append(f"{importer}:{','.join(map(str, lines))} -> {imported}")
    return out


def inner_imports(files: dict[str, Path]) -> dict[str, int]:
    """Per module: imports of ctroad modules made inside a function."""
    counts: dict[str, int] = {}
    for module, path in files.items():
        tree = ast.parse(path.read_text())
        n = 0
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").split(".")[0] == PACKAGE):
                        n += 1
                    elif isinstance(node, ast.Import):
                        n += sum(a.name.split(".")[0] == PACKAGE for a in node.names)
        if n:
            counts[module] = n
    return counts


def long_functions(paths: list[Path]) -> list[tuple[int, str]]:
    out = []
    for path in paths:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length >= LONG_FUNCTION:
                    out.append((length, f"{path.relative_to(ROOT)}:{node.lineno} {node.name}"))
    return sorted(out, reverse=True)


# -- the walk: definitions and the ctroad definitions their bodies refer to ---------------

class _Module:
    """One module's definitions (``Name``, ``Class.method``) and the names it binds."""

    def __init__(self, name: str, tree: ast.Module, is_package: bool):
        self.name = name
        self.defs: dict[str, ast.AST] = {}
        self.classes: set[str] = set()
        self.binds: dict[str, tuple[str, str | None]] = {}   # local name -> (module, attribute or None)
        package = name if is_package else name.rpartition(".")[0]
        for node in tree.body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                self.defs[node.name] = node
            elif isinstance(node, ast.ClassDef):
                self.defs[node.name] = node
                self.classes.add(node.name)
                for item in node.body:
                    if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        self.defs[f"{node.name}.{item.name}"] = item
        for node in ast.walk(tree):   # imports anywhere bind a name somewhere in the module
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(parts + ([base] if base else []))
                for a in node.names:
                    self.binds[a.asname or a.name] = (base, a.name)
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname:
                        self.binds[a.asname] = (a.name, None)
                    else:
                        self.binds[a.name.split(".")[0]] = (a.name.split(".")[0], None)


class Walk:
    def __init__(self, files: dict[str, Path]):
        self.modules = {name: _Module(name, ast.parse(path.read_text()), path.name == "__init__.py")
                        for name, path in files.items()}

    def resolve(self, module: str, name: str, depth: int = 0) -> str | None:
        """'module:qualname' of what `name` means in `module` (following re-exports)."""
        m = self.modules.get(module)
        if m is None or depth > 10:
            return None
        if name in m.defs:
            return f"{module}:{name}"
        if name in m.binds:
            target, attr = m.binds[name]
            if attr is None:
                return f"{target}:" if target in self.modules else None
            if f"{target}.{attr}" in self.modules:
                return f"{target}.{attr}:"
            return self.resolve(target, attr, depth + 1)
        return None

    def references(self, ref: str) -> list[str]:
        """The ctroad definitions `ref`'s body names, in the order it names them (a
        class: its methods; annotations are not followed)."""
        module, _, qual = ref.partition(":")
        m = self.modules[module]
        node = m.defs[qual]
        if isinstance(node, ast.ClassDef):
            return [f"{module}:{k}" for k in m.defs if k.startswith(qual + ".")]
        cls = qual.split(".")[0] if "." in qual else None
        found: list[tuple[int, int, str]] = []
        for sub in (n for stmt in node.body for n in ast.walk(stmt)):
            target = None
            if isinstance(sub, ast.Name):
                target = self.resolve(module, sub.id)
            elif isinstance(sub, ast.Attribute) and isinstance(sub.value, ast.Name):
                if sub.value.id in ("self", "cls") and cls and f"{cls}.{sub.attr}" in m.defs:
                    target = f"{module}:{cls}.{sub.attr}"
                else:
                    base = self.resolve(module, sub.value.id)
                    if base and base.endswith(":"):       # module.attr
                        target = self.resolve(base[:-1], sub.attr)
                    elif base:                             # Class.attr
                        bm, _, bq = base.partition(":")
                        if f"{bq}.{sub.attr}" in self.modules[bm].defs:
                            target = f"{bm}:{bq}.{sub.attr}"
            if target and not target.endswith(":") and target != ref:
                tm, _, tq = target.partition(":")
                if tq in self.modules[tm].classes and f"{tq}.__init__" in self.modules[tm].defs:
                    target = f"{tm}:{tq}.__init__"   # a class called: its constructor
                found.append((sub.lineno, sub.col_offset, target))
        return list(dict.fromkeys(t for *_, t in sorted(found)))

    def walk(self, start: str, goal_name: str) -> list[str]:
        """A reader's walk from `start` into the definition named `goal_name`: depth
        first, each definition's references in the order it makes them, keeping only
        those on a chain of references to the goal, and then what the goal itself
        refers to."""
        edges: dict[str, list[str]] = {}
        todo = deque([start])
        while todo:
            ref = todo.popleft()
            if ref in edges:
                continue
            edges[ref] = self.references(ref)
            todo.extend(t for t in edges[ref] if t not in edges)
        goals = {r for r in edges if r.partition(":")[2].split(".")[-1] == goal_name}
        back = defaultdict(set)
        for a, ts in edges.items():
            for t in ts:
                back[t].add(a)
        keep, todo = set(goals), deque(goals)
        while todo:                          # what leads to the goal
            for a in back[todo.popleft()]:
                if a not in keep:
                    keep.add(a)
                    todo.append(a)
        todo = deque(goals)
        while todo:                          # and what the goal leads to
            for t in edges[todo.popleft()]:
                if t not in keep:
                    keep.add(t)
                    todo.append(t)
        order: list[str] = []

        def visit(ref: str) -> None:
            order.append(ref)
            for t in edges[ref]:
                if t in keep and t not in order:
                    visit(t)
        visit(start)
        return order


def print_walk(walk: Walk, levels: list[list[str]]) -> None:
    """Rooms entered: each move into another module (returns counted); a climb: a move
    to a higher floor."""
    for start in WALK_FROM:
        if start.partition(":")[0] not in walk.modules:
            continue
        order = walk.walk(start, WALK_TO)
        rooms = [m for i, m in enumerate(r.partition(":")[0] for r in order)
                 if i == 0 or m != order[i - 1].partition(":")[0]]
        up = sum(floor_of(b, levels) < floor_of(a, levels) for a, b in zip(rooms, rooms[1:]))
        print(f"\nwalk {start} -> {WALK_TO}: {len(order)} definitions, {len(rooms)} rooms entered, {up} climbs")
        print("  " + " -> ".join(r.removeprefix(PACKAGE + ".") for r in rooms))


def lint(tree: Path) -> int:
    """Run import-linter's contracts on the linked tree (its exit code)."""
    from importlinter.cli import lint_imports   # import-linter reads its config on its own

    os.chdir(tree)   # import-linter puts the working directory first on sys.path
    return lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True, no_logo=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="run the contracts only")
    ap.add_argument("--top", type=int, default=12, help="largest modules listed")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="ctroad-layers-") as tmp:
        files = link_tree(Path(tmp))
        sys.path.insert(0, tmp)   # before the editable install's finder
        if args.check:
            return lint(Path(tmp))
        graph = grimp.build_graph(PACKAGE, cache_dir=None)
        levels = floors()
        loose = sorted(m for m in graph.modules if floor_of(m, levels) is None and m != PACKAGE)
        groups = circles(graph)
        up = climbs(graph, levels)
        inner = inner_imports(files)
        print(f"{len(graph.modules)} modules, {graph.count_imports()} imports, {len(levels)} floors")
        if loose:
            print(f"on no floor: {', '.join(loose)}")
        print(f"\nimport circles: {len(groups)}")
        for g in groups:
            print("  " + " <-> ".join(g))
        print(f"\nimports that run back up a floor: {len(up)}")
        for line in up:
            print("  " + line)
        print(f"\nimports of ctroad modules inside functions: {sum(inner.values())} in {len(inner)} files")
        for module, n in sorted(inner.items(), key=lambda kv: (-kv[1], kv[0]))[:args.top]:
            print(f"  {n:4d}  {module}")
        sizes = sorted(((len(p.read_text().splitlines()), m) for m, p in files.items()), reverse=True)
        print(f"\nlargest modules (lines):")
        for n, m in sizes[:args.top]:
            print(f"  {n:5d}  {m}")
        sources = sorted(set(files.values()) | set((ROOT / "benchmarks").rglob("*.py")))
        print(f"\nfunctions of {LONG_FUNCTION} lines or more (benchmarks too):")
        for n, where in long_functions(sources):
            print(f"  {n:5d}  {where}")
        print_walk(Walk(files), levels)
        print()
        return lint(Path(tmp))


if __name__ == "__main__":
    sys.exit(main())
