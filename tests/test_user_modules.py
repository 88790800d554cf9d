"""A user's own ``models.py`` and ``controllers.py`` beside a plug-in: the workbench occupies neither name.

The workbench's folders ``models/`` and ``controllers/`` are the subpackages ``workbench.models`` and
``workbench.controllers``; nothing imports a top-level ``models`` or ``controllers``, so the commonest module
names of research code stay the user's. Run through the real CLI and a real script, each in a fresh process
started in the user's folder.
"""

from __future__ import annotations

import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

USER_MODELS = "GAIN = 0.0\n"
USER_CONTROLLERS = textwrap.dedent(
    """
    import numpy as np

    class Base:
        def reset(self):
            pass
    """
)
PLUGIN = textwrap.dedent(
    """
    import numpy as np

    from controllers import Base
    from models import GAIN


    class Still(Base):
        '''Zero torque (the user's gain from their own models.py).'''

        def get_control_output(self, x, t):
            return np.array([GAIN * x[0], 0.0])
    """
)
SCRIPT = textwrap.dedent(
    """
    import sys

    import models
    import workbench as wb

    result = wb.score("ctrl.py:Still", "pendubot")
    assert models.GAIN == 0.0
    assert "workbench.models.systems" in sys.modules and sys.modules["models"].__file__.endswith("mine/models.py")
    print("score", result.criteria.score)
    """
)


@pytest.fixture
def user_folder(tmp_path: Path) -> Path:
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "models.py").write_text(USER_MODELS)
    (mine / "controllers.py").write_text(USER_CONTROLLERS)
    (mine / "ctrl.py").write_text(PLUGIN)
    (mine / "run.py").write_text(SCRIPT)
    return mine


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=600, check=False)


def test_a_plugin_beside_the_user_s_models_and_controllers_runs_through_the_cli(user_folder: Path) -> None:
    cli = Path(sys.executable).with_name("workbench")
    done = _run([str(cli), "check", "--system", "pendubot", "--controller", "ctrl.py:Still"], user_folder)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "ImportError" not in done.stdout + done.stderr


def test_a_script_beside_the_user_s_models_imports_workbench_and_scores(user_folder: Path) -> None:
    done = _run([sys.executable, "run.py"], user_folder)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "score 0.0" in done.stdout


def test_the_workbench_imports_no_top_level_models_or_controllers(tmp_path: Path) -> None:
    code = (
        "import sys, workbench as wb; wb.make('lqr', 'pendubot'); wb.score('lqr', 'pendubot');"
        "import workbench.cli, workbench.comparison;"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('models', 'controllers')))"
    )
    done = _run([sys.executable, "-c", code], tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "[]"


def test_package_data_is_found_by_the_package_names_only(tmp_path: Path) -> None:
    """Every shipped data folder resolves from a folder outside the checkout (where the top-level ``models`` and
    ``controllers`` folders are not importable), and no module looks one up under a top-level name."""
    root = Path(__file__).resolve().parents[1]
    bare = re.compile(r"""resources\.files\(\s*["'](models|controllers)["']""")
    offenders = [str(p.relative_to(root)) for folder in ("models", "controllers", "workbench")
                 for p in (root / folder).rglob("*.py") if bare.search(p.read_text())]  # fmt: skip
    assert offenders == []
    code = (
        "from workbench.controllers.v2_score_limit import limit_data_dir, read_shipped_limit;"
        "print(limit_data_dir().is_dir(), read_shipped_limit('acrobot')[1]['score'] > 0.7)"
    )
    done = _run([sys.executable, "-c", code], tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["True", "True"]
