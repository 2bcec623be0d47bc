"""The settings tables of docs/optimizers.md, made from the method configs.

Each table sits between ``<!-- options: NAME -->`` and ``<!-- end options -->``: NAME
``presets`` is the named configurations (``codesign.optim.PRESETS``) with the options
each sets, a method's name the options its config class adds, with their defaults in
each of its configurations and their meaning (the class docstring's ``Attributes``).
``python -m codesign.report.options [PAGE]`` rewrites the tables of PAGE in place.
"""

from __future__ import annotations

import dataclasses
import re
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from codesign.optim.presets import PRESETS
from codesign.optim.registry import config_class
from codesign.project import project_root

__all__ = ["PAGE", "attribute_docs", "options_table", "presets_table", "render"]

PAGE = project_root() / "docs" / "optimizers.md"
BLOCK = re.compile(r"(<!-- options: (\w+) -->\n).*?(<!-- end options -->)", re.S)
ATTRIBUTE = re.compile(r"^ {8}(\w+): (.*)$")


def attribute_docs(cls: type) -> dict[str, str]:
    """Each field's sentence in the ``Attributes`` sections of ``cls`` and its bases."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        text = (klass.__dict__.get("__doc__") or "").partition("Attributes:\n")[2]
        name = None
        for line in text.splitlines():
            match = ATTRIBUTE.match(line)
            if match:
                name, docs[match[1]] = match[1], match[2]
            elif name and line.startswith(" " * 12):
                docs[name] += " " + line.strip()
            elif line.strip():
                name = None
    return docs


def _cell(value: Any) -> str:
    """A value as a table shows it (markdown code, pipes escaped)."""
    return "`" + str(value).replace("|", "\\|") + "`"


def _text(sentence: str) -> str:
    """A docstring sentence in markdown."""
    return sentence.replace("``", "`").replace("|", "\\|")


def presets_table() -> str:
    """The named configurations, their methods and the options each sets."""
    rows = ["| config name (`method=`) | method | what differs from the defaults |",
            "| --- | --- | --- |"]
    for name, (method, options) in PRESETS.items():
        fields = dataclasses.fields(config_class(method))
        differs = ", ".join(_cell(f"{k}={v}") for k, v in options.items())
        rows.append(f"| `{name}` | {method} | "
                    f"{differs or ('(defaults)' if fields else '(no options)')} |")
    return "\n".join(rows) + "\n"


def options_table(method: str) -> str:
    """The options ``method``'s config class adds to its base's: each one's value in every
    configuration of the method and its meaning."""
    cls = config_class(method)
    inherited = {f.name for base in cls.__mro__[1:] if dataclasses.is_dataclass(base)
                 for f in dataclasses.fields(base)}
    names = [name for name, (m, _) in PRESETS.items() if m == method]
    configs = [cls(**PRESETS[name][1]) for name in names]
    docs = attribute_docs(cls)
    rows = ["| option | " + " | ".join(f"`{n}`" for n in names) + " | meaning |",
            "| --- | " + "--- | " * len(names) + "--- |"]
    for field in dataclasses.fields(cls):
        if field.name not in inherited:
            values = " | ".join(_cell(getattr(c, field.name)) for c in configs)
            rows.append(f"| `{field.name}` | {values} | {_text(docs[field.name])} |")
    return "\n".join(rows) + "\n"


def render(page: str) -> str:
    """``page`` with each of its tables made again."""
    def table(match: re.Match[str]) -> str:
        name = match[2]
        return match[1] + (presets_table() if name == "presets" else options_table(name)) \
            + match[3]

    return BLOCK.sub(table, page)


def main(argv: Sequence[str] | None = None) -> int:
    """Rewrite the tables of the page named first in ``argv`` (docs/optimizers.md)."""
    args = list(sys.argv[1:] if argv is None else argv)
    path = Path(args[0]) if args else PAGE
    path.write_text(render(path.read_text()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
