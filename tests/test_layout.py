"""The package's layout rules, checked from its own source: imports run one way, no cycles,
nothing imports the CLI, and the math core loads neither PyBullet nor matplotlib. And the
tests': test modules never import each other, robot tests import neither experiments nor the CLI."""

import ast
import subprocess
import sys
from pathlib import Path

import hmmr_bullet

PACKAGE = Path(hmmr_bullet.__file__).resolve().parent
TESTS = Path(__file__).resolve().parent
# a room may import rooms of a lower rank (and its own); robot sits beside core, and a scenario
# is made of data (synthetic demonstrations, LASA), never the other way round
RANK = {"errors": 0, "_version": 0, "interval": 0.1, "filekind": 0.1, "limits": 0.3, "atomic": 0.5, "bagio": 0.5, "npy": 0.5, "csvfile": 0.5, "processes": 1.5, "core": 1, "robot": 1,
        "data": 2, "scenario": 2.5,
        "experiments": 3, "output": 4, "cli": 5, "__init__": 6, "__main__": 6}


def _module_name(path: Path) -> str:
    parts = ("hmmr_bullet",) + path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph() -> dict[str, set[str]]:
    """Module -> the package modules it imports (every import statement, nested ones too)."""
    files = {_module_name(p): p for p in PACKAGE.rglob("*.py")}
    graph = {}
    for name, path in files.items():
        pkg = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    up = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                cands = [base] + [f"{base}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                cands = [a.name for a in node.names]
            else:
                continue
            deps |= {c for c in cands if c in files and c != name and not name.startswith(c + ".")}
        graph[name] = deps
    return graph


def _room(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


def test_the_import_graph_has_no_cycle():
    graph = import_graph()
    state: dict[str, int] = {}

    def visit(v, stack):
        state[v] = 1
        for w in sorted(graph[v]):
            assert state.get(w) != 1, "import cycle: " + " -> ".join(stack + [v, w])
            if w not in state:
                visit(w, stack + [v])
        state[v] = 2

    for v in sorted(graph):
        if v not in state:
            visit(v, [])


def test_imports_run_one_way_and_nothing_imports_the_cli():
    for module, deps in import_graph().items():
        if module == "hmmr_bullet.__main__":  # `python -m hmmr_bullet`: an entry point, like the script
            continue
        for dep in deps:
            a, b = _room(module), _room(dep)
            if a == b:
                continue
            assert b != "cli", f"{module} imports the CLI ({dep})"
            assert RANK[b] < RANK[a], (f"{module} ({a}) imports {dep} ({b}): imports must run "
                                       f"cli -> output -> experiments -> scenario/data -> core, robot beside core")


def test_the_core_imports_neither_pybullet_nor_matplotlib():
    code = ("import sys, hmmr_bullet.core, hmmr_bullet.data, hmmr_bullet.scenario; "
            "print(sorted(m for m in ('pybullet', 'matplotlib') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_graph_builder_finds_relative_imports():
    """The checks above are not blind: relative imports at every depth are found."""
    graph = import_graph()
    assert "hmmr_bullet.core.gmr" in graph["hmmr_bullet.core.controller"]
    assert "hmmr_bullet.scenario.config" in graph["hmmr_bullet.scenario.scenario"]
    assert "hmmr_bullet.errors" in graph["hmmr_bullet.core.model_file"]  # from ..errors
    assert "hmmr_bullet.cli.common" in graph["hmmr_bullet.cli.sim"]  # from .common import


def test_output_starts_its_processes_without_experiments():
    """The figure pool shares the process helpers with the experiments' pools
    (hmmr_bullet.processes), not through them."""
    graph = import_graph()
    assert "hmmr_bullet.processes" in graph["hmmr_bullet.output.figure_pool"]
    assert not [d for d in graph["hmmr_bullet.output.figure_pool"] if d.startswith("hmmr_bullet.experiments")]


def test_the_cli_is_thin():
    """Every function of the CLI fits on a screen (at most 40 lines) and takes at most 6
    parameters: the work is the experiments' and output's."""
    too_big = []
    for path in sorted((PACKAGE / "cli").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                n_params = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + bool(a.vararg) + bool(a.kwarg)
                n_lines = node.end_lineno - node.lineno + 1
                if n_lines > 40 or n_params > 6:
                    too_big.append(f"{path.name}:{node.name} ({n_lines} lines, {n_params} parameters)")
    assert not too_big, too_big


def _imports_of(path: Path) -> set[str]:
    """Every module an import statement of the test file ``path`` names, nested ones too:
    ``import a.b`` names ``a.b``, ``from a import b`` names ``a`` and ``a.b``, and a relative
    import is named with its leading dots (``from .x import y`` names ``.x``)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                names.add("." * node.level + (node.module or ""))
            else:
                names |= {node.module} | {f"{node.module}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
    return names


def test_test_modules_never_import_each_other():
    """Helpers are shared as conftest.py fixtures, not by importing another test module (or conftest)."""
    bad = {f"{p.relative_to(TESTS)}: {m}" for p in sorted(TESTS.rglob("*.py")) for m in _imports_of(p)
           if m == "tests" or m.startswith(("tests.", "."))}
    assert not bad, sorted(bad)


def test_robot_tests_import_neither_experiments_nor_the_cli():
    """The robot layer is tested on its own: tests/robot imports no layer above it
    (experiments, output, cli)."""
    above = ("hmmr_bullet.experiments", "hmmr_bullet.cli", "hmmr_bullet.output")
    bad = {f"{p.name}: {m}" for p in sorted((TESTS / "robot").glob("*.py")) for m in _imports_of(p)
           if m in above or m.startswith(tuple(a + "." for a in above))}
    assert not bad, sorted(bad)


def test_the_test_import_reader_is_not_blind(tmp_path):
    """The two checks above see every form of import: absolute, ``from package import module``,
    relative, and imports inside functions."""
    src = tmp_path / "test_x.py"
    src.write_text("import tests.conftest\nfrom .test_a import f\nfrom . import test_b\n"
                   "from hmmr_bullet import cli\ndef g():\n    from hmmr_bullet.experiments.sim import plan_sim\n")
    assert {"tests.conftest", ".test_a", ".", "hmmr_bullet.cli", "hmmr_bullet.experiments.sim"} <= _imports_of(src)
    assert "hmmr_bullet.cli" in _imports_of(TESTS / "cli" / "test_robots.py")
