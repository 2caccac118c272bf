"""The project's Python modules import each other without cycles and in layers.

Every ``.py`` module of ``ros2_ws/src/<package>/<package>/`` is parsed with :mod:`ast`;
every ``import`` and ``from ... import`` (absolute or relative, at module level or inside a
function) that names one of the project's own modules is an edge of the graph. A cycle
makes the import order matter and hides which module is the foundation; the layering
keeps the base package below the planner, the planner below the deconfliction and all
three below the simulator.
"""

from __future__ import annotations

import ast
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"

LAYERS = {
    "l2f_core": {"l2f_planner", "l2f_deconflict", "l2f_sim"},
    "l2f_planner": {"l2f_deconflict", "l2f_sim"},
    "l2f_deconflict": {"l2f_sim"},
}
"""Package -> the project packages it must not import."""


def project_modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of every package (no tests)."""
    modules = {}
    for package in sorted(p for p in SRC.glob("*/*") if (p / "__init__.py").is_file()):
        if package.name != package.parent.name:
            continue
        for path in sorted(package.rglob("*.py")):
            parts = path.relative_to(package.parent).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _deepest_module(name: str, modules) -> str | None:
    """The longest prefix of dotted ``name`` that is a project module, or None."""
    parts = name.split(".")
    for cut in range(len(parts), 0, -1):
        if ".".join(parts[:cut]) in modules:
            return ".".join(parts[:cut])
    return None


def _imports(path: Path, module: str, modules) -> set[str]:
    """The project modules one file imports (module level and inside functions)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module.split(".") if path.name == "__init__.py" else module.split(".")[:-1]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(_deepest_module(alias.name, modules) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for alias in node.names:  # ``from pkg import module`` names that module
                sub = f"{target}.{alias.name}"
                found.add(sub if sub in modules else _deepest_module(target, modules))
    found.discard(None)
    found.discard(module)
    return found


def import_graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports."""
    modules = project_modules()
    return {name: _imports(path, name, modules) for name, path in modules.items()}


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle as ``[a, b, ..., a]``, or None (iterative depth-first search)."""
    white, grey, black = 0, 1, 2
    colour = dict.fromkeys(graph, white)
    for root in sorted(graph):
        if colour[root] != white:
            continue
        stack = [(root, iter(sorted(graph[root])))]
        path = [root]
        colour[root] = grey
        while stack:
            node, children = stack[-1]
            child = next(children, None)
            if child is None:
                colour[node] = black
                stack.pop()
                path.pop()
            elif colour.get(child, black) == grey:
                return path[path.index(child) :] + [child]
            elif colour.get(child) == white:
                colour[child] = grey
                path.append(child)
                stack.append((child, iter(sorted(graph[child]))))
    return None


def test_the_graph_sees_the_packages():
    graph = import_graph()
    assert {"l2f_core", "l2f_planner", "l2f_deconflict", "l2f_sim"} <= set(graph)
    assert any(m.startswith("l2f_core.") for dest in graph.values() for m in dest)


def test_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_packages_import_only_the_layers_below():
    wrong = [
        f"{module} imports {dest}"
        for module, dests in sorted(import_graph().items())
        for dest in sorted(dests)
        if dest.split(".")[0] in LAYERS.get(module.split(".")[0], ())
    ]
    assert not wrong, "imports against the layering:\n" + "\n".join(wrong)
