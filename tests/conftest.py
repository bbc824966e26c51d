"""Test session setup: kernels interpreted and cached in a temporary directory.

Compiling the kernels to C takes most of a cold run's time and writes into the
user's own cache; the tests evaluate CasADi's interpreted functions instead
(the same results, see tests/test_kernels.py), and the tests that check the
compiled path turn compilation back on for themselves (``compiled`` fixture).
"""

import os
import shutil
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings

ROOT = Path(__file__).resolve().parents[1]
_CACHE = tempfile.mkdtemp(prefix="aej-test-cache-")
os.environ["AEJ_CACHE_DIR"] = _CACHE
os.environ["AEJ_COMPILE"] = "0"

# The property tests draw the same cases at every run (a run's verdict does not
# depend on its luck); HYPOTHESIS_PROFILE=explore draws new ones to look for
# faults no earlier run met.
settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore")
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture
def compiled(monkeypatch):
    """Let this test build native kernels (into the session's temporary cache), at -O0 only:
    the same IEEE arithmetic as the package's -Og (no fast-math either way), in less time;
    nothing is handed to a background build at exit."""
    from aej.kernels import compile as kernel_compile

    monkeypatch.setenv("AEJ_COMPILE", "1")
    monkeypatch.setattr(kernel_compile, "OPTIMIZE_AT_EXIT", False)
    monkeypatch.setattr(kernel_compile, "OPTIMIZED", "-O0")
    monkeypatch.setattr(kernel_compile, "QUICK", "-O0")


@pytest.fixture(scope="session")
def model():
    import aej

    return aej.load_robot("planar_4p")


@pytest.fixture(scope="session")
def derived():
    from codegen.derive import derive
    from codegen.spec import load_spec

    return derive(load_spec(ROOT / "robots" / "planar_4p.yaml"))


def generated_robot(tmp_path, text, name="robot"):
    """The model of a robot file written from ``text`` into ``tmp_path`` and generated there."""
    import aej
    from codegen import cli as gen_cli

    robot = tmp_path / f"{name}.yaml"
    robot.write_text(text)
    assert gen_cli.main([str(robot), "--out", str(tmp_path / "gen")]) == 0
    return aej.load_robot(str(robot), tmp_path / "gen")


def paper_task(name):
    """A shipped task by name (tasks/<name>.yaml)."""
    import aej

    return aej.load_task(ROOT / "tasks" / f"{name}.yaml")
