"""The package's layers, read from its imports: no module imports a layer below it in this list
(model, run, analysis, sweep, study/validation, cli), nothing outside cli/ parses command lines,
no import cycle; and its sizes: no module over MAX_MODULE_LINES lines, no function over
MAX_FUNCTION_LINES (docstring included)."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "omm_coreshell"
LAYER = {"model": 0, "run": 1, "analysis": 2, "sweep": 3, "study": 4, "validation": 4, "cli": 5}
#: A module longer than this holds more than one role: split it.
MAX_MODULE_LINES = 900
#: A function longer than this (docstring included) does more than one step: name its steps.
MAX_FUNCTION_LINES = 150


def _modules() -> dict[str, Path]:
    out = {}
    for p in ROOT.rglob("*.py"):
        parts = p.with_suffix("").relative_to(ROOT.parent).parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = p
    return out


def _imports(name: str, path: Path, modules) -> set[str]:
    """The package modules that ``name`` imports anywhere in its body (functions included)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        targets = []
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [module] + [f"{module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        found |= {t for t in targets if t in modules and t != name}
    return found


def _layer(name: str):
    parts = name.split(".")
    return LAYER.get(parts[1]) if len(parts) > 1 else None


def test_no_module_imports_a_layer_below_it():
    modules = _modules()
    upward = []
    for name, path in modules.items():
        for target in _imports(name, path, modules):
            if _layer(name) is not None and _layer(target) is not None and _layer(target) > _layer(name):
                upward.append(f"{name} -> {target}")
    assert not upward, upward


def test_only_cli_parses_command_lines():
    offenders = [
        name
        for name, path in _modules().items()
        if _layer(name) is not None and name.split(".")[1] != "cli" and "argparse" in path.read_text()
    ]
    assert not offenders, offenders


def test_no_import_cycle():
    modules = _modules()
    graph = {name: _imports(name, path, modules) - {"omm_coreshell"} for name, path in modules.items()}
    state, cycles = {}, []

    def visit(u, stack):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                cycles.append(stack[stack.index(v) :] + [v])
            elif not state.get(v):
                visit(v, stack)
        stack.pop()
        state[u] = 2

    for name in sorted(graph):
        if not state.get(name):
            visit(name, [])
    assert not cycles, cycles


def test_no_module_is_too_long():
    lines = {name: len(path.read_text().splitlines()) for name, path in _modules().items()}
    long = {name: n for name, n in lines.items() if n > MAX_MODULE_LINES}
    assert not long, long


def test_no_function_is_too_long():
    long = {}
    for name, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long[f"{name}.{node.name}"] = n
    assert not long, long


def test_only_cli_touches_pyplot():
    """Figures are bare Figures (analysis.plot.new_figure): importing the package never switches the
    session's backend or opens a window; only cli/ may use pyplot."""
    offenders = []
    for name, path in _modules().items():
        if _layer(name) is None or name.split(".")[1] == "cli":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                imported = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
            else:
                imported = []
            if "matplotlib.pyplot" in imported:
                offenders.append(f"{name}: imports pyplot")
            is_use = isinstance(node, ast.Attribute) and node.attr == "use"
            if is_use and getattr(node.value, "id", "") == "matplotlib":
                offenders.append(f"{name}: matplotlib.use")
    assert not offenders, offenders
