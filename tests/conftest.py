from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def root():
    return ROOT


@pytest.fixture(scope="session")
def model():
    from aej.model import load_model

    return load_model("planar_4p")


@pytest.fixture(scope="session")
def derived():
    from codegen.derive import derive
    from codegen.spec import load_robot

    return derive(load_robot(ROOT / "robots" / "planar_4p.yaml"))
