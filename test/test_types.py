"""The package type-checks: mypy over bridge_modal/ with the project's configuration
(pyproject.toml, [tool.mypy]) reports no error, as ros2/demos' packages run their linters
as tests."""

from __future__ import annotations

import subprocess
import sys

from conftest import ROOT


def test_mypy_finds_no_error_in_the_package():
    r = subprocess.run([sys.executable, "-m", "mypy", "--config-file",
                        str(ROOT / "pyproject.toml")], cwd=ROOT, capture_output=True,
                       text=True)
    errors = [line for line in r.stdout.splitlines() if ": error:" in line]
    assert r.returncode == 0 and not errors, "\n".join(errors[:40]) or r.stdout + r.stderr
    assert "Success: no issues found" in r.stdout
