"""The documentation site: the env pages are what the generator writes, and mkdocs builds it strictly
(every link and every API reference resolves)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_env_pages_are_generated_from_the_docstring(tmp_path):
    spec = importlib.util.spec_from_file_location("make_env_pages", ROOT / "docs" / "make_env_pages.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    for fresh in module.main(tmp_path):
        committed = ROOT / "docs" / "envs" / fresh.name
        assert committed.exists() and committed.read_text() == fresh.read_text(), \
            f"docs/envs/{fresh.name} is out of date: run python docs/make_env_pages.py"


def test_mkdocs_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "site" / "envs" / "SweeperRandom-v0" / "index.html").exists()
