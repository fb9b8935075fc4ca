"""The public API as a user meets it: ``help(slamviz)`` short, every public name listed once in
the module docstring, ``dir`` and the type-checking imports, and the verbs the tour uses."""

from __future__ import annotations

import ast
import os
import pydoc
import re
import subprocess
import sys

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH, ROOT

import slamviz

HELP_LINES = 80  # the docstring's list and pydoc's few sections; the names' own docs were 688 lines


def public_names() -> list[str]:
    return sorted(slamviz._HOMES)


def test_help_is_the_docstring_and_the_names_not_every_name_s_documentation():
    for name in public_names():
        getattr(slamviz, name)  # loaded names too: help must not grow once they are used
    text = pydoc.render_doc(slamviz, renderer=pydoc.plaintext)
    assert len(text.splitlines()) <= HELP_LINES, text
    assert "Methods defined here" not in text and "load             a data file" in text


def test_every_public_name_has_one_line_in_the_docstring_and_nothing_else_does():
    listing = slamviz.__doc__.split("The public names")[1].split("\n\n")[1]
    listed = [line.split()[0] for line in listing.splitlines()]
    assert sorted(listed) == public_names() and len(listed) == len(set(listed))


def test_dir_lists_the_public_names_for_completion_and_the_type_checker_sees_each():
    assert dir(slamviz) == sorted([*public_names(), "__version__"])
    tree = ast.parse((ROOT / "slamviz" / "__init__.py").read_text())
    checking = next(node for node in tree.body if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test))
    imported = [(node.module, alias.name, alias.asname) for node in checking.body for alias in node.names]
    assert sorted(imported) == sorted((home, name, name) for name, home in slamviz._HOMES.items())


def test_importing_slamviz_loads_none_of_its_names():
    code = "import sys, slamviz\nprint(sorted(m for m in sys.modules if m.startswith('slamviz.')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


@pytest.fixture(scope="module")
def course():
    return slamviz.load(BUNDLED_DATA, truth=str(BUNDLED_TRUTH))


def test_sweep_runs_the_values_given_one_run_each_with_its_errors(course):
    results = slamviz.sweep(course, {"sigma_r": [0.04, 0.8], "update": ["batch"]}, workers=1)
    assert [r.run.name for r in results] == ["sigma_r=0.04", "sigma_r=0.8", "update=batch"]
    assert all(len(r.steps) == 59 and r.errors.mean_euclidean > 0 for r in results)
    assert results[1].errors.mean_euclidean != results[0].errors.mean_euclidean


def test_errors_table_is_eval_s_table(course):
    ekf = slamviz.filter_for(course)
    list(slamviz.run(course, ekf))
    table = slamviz.errors_table(slamviz.landmark_errors(ekf, course.truth)).splitlines()
    assert table[0].startswith("landmark   estimate (x, y)") and len(table) == 8
    assert table[-1].startswith("mean") and "0.2222" in table[-1]


def test_a_sweep_at_a_scripts_top_level_says_how_to_guard_it(tmp_path):
    """Each spawned worker imports the script first; an unguarded call fails there, and the
    parent's line said only that a worker died (out of memory?)."""
    script = tmp_path / "study.py"
    script.write_text('import slamviz\nslamviz.sweep(slamviz.load("course"), {"sigma_r": [0.04, 0.08]}, workers=1)\n')
    result = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, cwd=tmp_path,
                            env=dict(os.environ, SLAMVIZ_CACHE=str(tmp_path / "cache")), timeout=120)
    assert result.returncode == 1
    assert 'from a script such as study.py, call slamviz under if __name__ == "__main__"' in result.stderr.splitlines()[-1]
    guarded = script.read_text().replace("slamviz.sweep", 'if __name__ == "__main__":\n    slamviz.sweep')
    script.write_text(guarded)
    assert subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          env=dict(os.environ, SLAMVIZ_CACHE=str(tmp_path / "cache")), timeout=120).returncode == 0


@pytest.mark.parametrize("parameters, workers, says", [
    ({"sigma_r": []}, None, "sigma_r has no values"),
    ({}, None, "no setting to vary"),
    ({"sigma_r": "abc"}, None, "sigma_r: expected a list of values, found 'abc'"),
    ({"update": "batch"}, None, "update: expected a list of values, found 'batch'"),
    ({"sigma_r": None}, None, "sigma_r: expected a list of values, found None"),
    ({"sigma_r": [True]}, None, "Sigmas.sigma_r: expected a finite number >= 0, found True"),
    ({"sigma_r": [10**400]}, None, "Sigmas.sigma_r"),
    ({"sigma_r": [0.1]}, 0, "sweep: workers: expected a whole number >= 1, found 0"),
])
def test_a_sweep_refuses_what_it_cannot_run_as_a_config_error(parameters, workers, says):
    from slamviz.errors import ConfigError

    with pytest.raises(ConfigError, match=re.escape(says)):
        slamviz.sweep(slamviz.load(BUNDLED_DATA), parameters, workers=workers)


def test_low_precision_sigmas_are_squared_in_doubles():
    """is_sigma checks the square in doubles; R and Q squared in float32 overflowed to inf."""
    import numpy as np

    sigmas = slamviz.Sigmas(sigma_x=np.float32(1e20), sigma_r=np.float16(1e3))
    assert np.isfinite(sigmas.R).all() and sigmas.R[0, 0] == pytest.approx(1e40, rel=1e-6)
    assert sigmas.Q[1, 1] == pytest.approx(1e6, rel=1e-3)
