"""The mode legend is MODES wherever it is written: the export docstring and docs/analysis.md (the
``mode`` field's codes), docs/sweeps.md and the mode map (the stripes' order), ``analyze --help``.
The files the exports write carry it too (tests/analysis/test_export.py)."""

import re
from pathlib import Path

from omm_coreshell.analysis import export
from omm_coreshell.analysis.modes import MODES
from omm_coreshell.cli.main import _parser
from omm_coreshell.sweep.modemap import MODE_ORDER

DOCS = Path(__file__).resolve().parents[2] / "docs"
CODES = ", ".join(f"{k} {m}" for k, m in enumerate(MODES))  # "0 smooth, 1 groove, 2 bend, ..."


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


def test_the_mode_codes_are_written_as_modes_numbers_them():
    assert export.MODE_LEGEND == CODES
    assert export.MODE_CODES == {f"mode_{m}": k for k, m in enumerate(MODES)}
    assert f"(:data:`MODE_LEGEND`: {CODES})" in flat(export.__doc__)
    assert f"the index in `MODES` ({CODES})" in flat((DOCS / "analysis.md").read_text())


def test_the_order_of_the_modes_is_modes_order():
    assert MODE_ORDER == MODES
    assert f"(in the order {', '.join(MODES)})" in flat((DOCS / "sweeps.md").read_text())


def test_analyze_help_lists_every_mode():
    help_text = flat(_parser("analyze")._subparsers._group_actions[0].choices["analyze"].format_help())
    assert f"The modes: {', '.join(MODES)}." in help_text
