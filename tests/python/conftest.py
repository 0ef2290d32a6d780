"""Shared fixtures of the Python tests of the packed FMU.

The FMU is built and packed by `cargo build -p packaging --release`
(scripts/test.sh does it). A missing FMU is a failure, not a skip: a test
run that silently skips the FMU tests would look green while testing nothing.
"""

import os
import shutil

import pytest

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", ".."))
FMU_PATH = os.path.join(ROOT, "target", "fmu", "MovableBridgePowertrain.fmu")


@pytest.fixture(scope="session")
def fmu_path():
    """Path of the packed FMU; fails the test if it is not there."""
    if not os.path.isfile(FMU_PATH):
        pytest.fail(f"{FMU_PATH} is missing: pack the FMU first with "
                    f"`cargo build -p packaging --release` (scripts/test.sh does)", pytrace=False)
    return FMU_PATH


@pytest.fixture(scope="session")
def model_description(fmu_path):
    """The modelDescription as FMPy reads it (without validation: that is a test of its own)."""
    from fmpy import read_model_description
    return read_model_description(fmu_path, validate=False)


@pytest.fixture(scope="session")
def unzipdir(fmu_path, tmp_path_factory):
    """The FMU extracted once for the whole session (simulate_fmu and FMU2Slave
    accept the directory, which keeps the suite fast)."""
    from fmpy import extract
    d = str(tmp_path_factory.mktemp("fmu"))
    extract(fmu_path, unzipdir=d)
    yield d
    shutil.rmtree(d, ignore_errors=True)
