"""The package's shape: layers that import only downward, no cycles, a light core, one home for
format knowledge, small modules (the Python API example is docs/api.md's, run by test_docs)."""

from __future__ import annotations

import ast
import re
import subprocess
import sys

import pytest
from conftest import ROOT

PACKAGE = ROOT / "slamviz"


def module_name(path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imports(path, types_too: bool = False) -> set[str]:
    """The slamviz modules ``path`` imports (anywhere in it, but not under ``if TYPE_CHECKING``
    unless ``types_too``)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    type_only = set() if types_too else {
        id(node)
        for block in ast.walk(tree)
        if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
        for stmt in block.body
        for node in ast.walk(stmt)
    }
    found = set()
    for node in ast.walk(tree):
        if id(node) in type_only:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("slamviz"):
            for alias in node.names:  # "from slamviz.core import numerics" imports a module
                sub = f"{node.module}.{alias.name}"
                found.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists() else node.module)
        elif isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith("slamviz")}
    return found


def graph(types_too: bool = False) -> dict[str, set[str]]:
    return {module_name(p): imports(p, types_too) for p in PACKAGE.rglob("*.py")}


def test_the_package_has_no_import_cycle_not_even_among_type_only_imports():
    edges = graph(types_too=True)
    state: dict[str, int] = {}  # 1 on the current path, 2 done
    path: list[str] = []

    def visit(node: str) -> None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(edges.get(node, ())):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join(path[path.index(nxt):] + [nxt]))
            if nxt not in state:
                visit(nxt)
        path.pop()
        state[node] = 2

    for node in sorted(edges):
        if node not in state:
            visit(node)


def test_each_layer_imports_only_the_layers_below_it():
    below = {
        "slamviz.core": {"slamviz.core"},
        "slamviz.dataset": {"slamviz.core", "slamviz.dataset", "slamviz.errors"},
        "slamviz.studies": {"slamviz.core", "slamviz.dataset", "slamviz.studies", "slamviz.errors"},
        # grading a class is a study of submissions: it runs where studies run (studies.pool)
        "slamviz.teaching": {
            "slamviz.core", "slamviz.dataset", "slamviz.studies.pool", "slamviz.teaching", "slamviz.errors",
        },
    }
    for module, targets in graph().items():
        for layer, allowed in below.items():
            if module == layer or module.startswith(layer + "."):
                bad = [t for t in targets if not any(t == a or t.startswith(a + ".") for a in allowed)]
                assert not bad, f"{module} imports {bad}"


def test_the_core_imports_neither_rerun_nor_argparse():
    code = (
        "import sys, slamviz.core.filters, slamviz.core.run, slamviz.core.evaluation, slamviz.core.consistency, "
        "slamviz.dataset, slamviz.dataset.simulate\n"
        "print(sorted(m for m in ('rerun', 'argparse') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_eval_imports_neither_rerun_nor_the_forms_it_does_not_run():
    """The course's eval: no viewer, and neither the association layer nor the compressed form
    (about 45 ms of its start-up, benchmarks/startup.py); eval --form compressed imports its own."""
    def imported(*args: str) -> str:
        code = (
            "import sys, runpy\nsys.argv = ['slamviz', 'eval', *%r]\n"
            "try:\n    runpy.run_module('slamviz', run_name='__main__')\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('rerun', 'slamviz.core.filters.associating', 'slamviz.core.filters.compressed', "
            "'slamviz.core.association.jcbb') if m in sys.modules))" % ([str(ROOT / "data" / "data.txt"), *args],)
        )
        return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip().splitlines()[-1]

    assert imported() == "[]"
    assert imported("--form", "compressed") == "['slamviz.core.filters.compressed']"


def test_play_does_not_import_pandas_and_pyarrow_still_converts_it_after(tmp_path):
    """pyarrow imported pandas (0.24 s of play's start-up) at its first conversion of a list, to
    ask whether it was a pandas object; the CLI asks that first question with pandas hidden. Once
    something asks pyarrow for pandas by name (``from_pandas``), it converts pandas objects as usual."""
    pytest.importorskip("pandas")
    argv = ["slamviz", "play", str(ROOT / "data" / "data.txt"), "--save", str(tmp_path / "x.rrd")]
    code = (
        f"import sys, runpy\nsys.argv = {argv!r}\n"
        "try:\n    runpy.run_module('slamviz', run_name='__main__')\nexcept SystemExit:\n    pass\n"
        "print('pandas' in sys.modules)\n"
        "import pandas as pd, pyarrow as pa\n"
        "print(pa.Table.from_pandas(pd.DataFrame({'a': [1]})).num_rows, pa.array(pd.Series([1.5, None])).to_pylist(),\n"
        "      pa.array(pd.Categorical(['u', 'v'])).type)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.splitlines()
    assert out[-2] == "False"
    assert out[-1].startswith("1 [1.5, None] dictionary<")  # pandas' missing value a null, a categorical a dictionary


def test_snapshot_imports_neither_the_recorder_nor_the_filter_options(tmp_path):
    """Rendering a recording needs the viewer, not what records one (its start-up is the shot's budget)."""
    code = (
        "import sys, runpy\nsys.argv = ['slamviz', 'snapshot', r'%s', '-o', r'%s']\n"
        "try:\n    runpy.run_module('slamviz', run_name='__main__')\nexcept SystemExit:\n    pass\n"
        "print(sorted(m for m in ('slamviz.sinks.rerun.recorder', 'slamviz.sinks.rerun.blueprint', 'slamviz.cli.options', "
        "'slamviz.sinks.rerun.viewer') if m in sys.modules))" % (tmp_path / "none.rrd", tmp_path / "x.png")
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "['slamviz.sinks.rerun.viewer']"  # the viewer was reached


def test_only_the_dataset_package_compares_format_names():
    pattern = re.compile(r"\.format\s*(==|!=|in\b|not in\b)")
    offenders = [
        f"{p.relative_to(ROOT)}:{i}"
        for p in PACKAGE.rglob("*.py")
        if "dataset" not in p.relative_to(PACKAGE).parts
        for i, line in enumerate(p.read_text(encoding="utf-8").splitlines(), 1)
        if pattern.search(line)
    ]
    assert offenders == []


def test_no_module_is_over_400_lines():
    long = {str(p.relative_to(ROOT)): n for p in PACKAGE.rglob("*.py") if (n := len(p.read_text().splitlines())) > 400}
    assert long == {}
