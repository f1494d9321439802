"""Every example in examples/ runs as shipped (the README points new users at them)."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = sorted((Path(__file__).parent.parent / "examples").glob("*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_example_runs(path):
    subprocess.run([sys.executable, str(path)], check=True, capture_output=True, text=True, timeout=600)
