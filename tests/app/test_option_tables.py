"""docs/optimizers.md's settings tables are made from the method configs."""

from __future__ import annotations

import dataclasses

from codesign.optim import OPTIMIZERS, config_class
from codesign.report.options import PAGE, attribute_docs, render


def test_the_committed_tables_are_the_generated_ones() -> None:
    """Each table equals what ``python -m codesign.report.options`` makes, and every method
    with options has one."""
    text = PAGE.read_text()
    assert render(text) == text
    for method in OPTIMIZERS:
        if dataclasses.fields(config_class(method)):
            assert f"<!-- options: {method} -->" in text, method
    assert "<!-- options: presets -->" in text


def test_every_option_has_its_sentence() -> None:
    """The tables' meanings come from the config docstrings: one for every field."""
    for method in OPTIMIZERS:
        cls = config_class(method)
        assert set(attribute_docs(cls)) == {f.name for f in dataclasses.fields(cls)}, method
