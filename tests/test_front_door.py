"""The front door: every name in omm_coreshell.__all__ is there, and the examples of its docstring
run (doctest; the scene is built and handed to OpenMM, not run)."""

import doctest

import omm_coreshell


def test_all_names_exist():
    missing = [name for name in omm_coreshell.__all__ if not hasattr(omm_coreshell, name)]
    assert not missing, missing
    for name in ("open_run", "RunData", "make_simulation"):
        assert name in omm_coreshell.__all__


def test_module_docstring_examples():
    result = doctest.testmod(omm_coreshell, verbose=False, report=True)
    assert result.failed == 0
    assert result.attempted >= 4  # the examples that are not skipped did run
