"""Shared fixtures: the platforms to test on, the --runslow switch, and the short compression that
several modules read (built once per test run)."""

import openmm
import pytest


def _platforms():
    names = [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]
    out = [("Reference", None), ("CPU", None)]
    for gpu in ("CUDA", "OpenCL"):
        if gpu in names:
            out += [(gpu, p) for p in ("single", "mixed", "double")]
    return out


PLATFORMS = _platforms()
PLATFORM_IDS = [name if p is None else f"{name}-{p}" for name, p in PLATFORMS]


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(params=PLATFORMS, ids=PLATFORM_IDS)
def platform(request):
    """(name, precision) of every platform present: Reference and CPU always."""
    return request.param


@pytest.fixture(scope="session")
def thin_compression(tmp_path_factory):
    """The shared short compression, run once per test run: (folder, scene) of shells.THIN compressed
    to its target.  Read only: a test that analyzes, exports or changes it works on a copy
    (``shutil.copytree(folder, ...)``)."""
    from shells import THIN, scene

    from omm_coreshell import run_scene

    s = scene(THIN)
    out = tmp_path_factory.mktemp("thin_compression") / "run"
    run_scene(s, out, progress=False)
    return out, s


@pytest.fixture(scope="session")
def base_built():
    """build_system of shells.BASE (every term), once per test run.  Read only: its System is
    shared, so a test that changes forces or rest angles builds its own."""
    from shells import BASE, scene

    from omm_coreshell import build_system

    return build_system(scene(BASE))
