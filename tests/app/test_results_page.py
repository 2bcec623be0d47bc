"""docs/results.md is made by the command on its first line, from the experiments that
command names: the committed records give the committed text, and a user's own run in
``results/`` changes nothing of it."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import pytest

from codesign.app.config import REPO_ROOT
from codesign.report.cli import main as report
from codesign.report.collect import from_records
from codesign.report.tables import split_setups, table1, table2, to_summary_markdown
from codesign.results.record import find

from .conftest import SMOKE, Store

PAGE = REPO_ROOT / "docs" / "results.md"
GALLERY = ("## Best hands", "## Where the runs stand")  # the section rendered with PyBullet


def documented_command() -> list[str]:
    """The arguments of ``python -m codesign.report`` on the page's first line."""
    first = PAGE.read_text().splitlines()[0]
    words = shlex.split(first.split("`")[1])
    assert words[:3] == ["python", "-m", "codesign.report"], first
    return words[3:]


def without_gallery(text: str) -> str:
    """The page less its first line (the command) and its gallery section."""
    body = text.split("\n", 1)[1]
    if GALLERY[0] not in body:  # written with --no-gallery
        return body
    start, end = (body.index(heading) for heading in GALLERY)
    return body[:start] + body[end:]


@pytest.fixture(scope="module")
def checkout(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding a copy of the experiments the command reports, as ``results/``."""
    root = tmp_path_factory.mktemp("checkout")
    for source in documented_command():
        if not source.startswith("-") and (REPO_ROOT / source).is_dir():
            shutil.copytree(REPO_ROOT / source, root / source)
    return root


def tables(root: Path, monkeypatch: pytest.MonkeyPatch, *args: str) -> str:
    """The page the documented command (or ``args``) writes in ``root``, without the
    gallery (the tables and text; the gallery's pictures take minutes to render)."""
    monkeypatch.chdir(root)
    argv = [*(args or documented_command()), "--no-gallery", "--no-mlflow"]
    out = Path(argv[argv.index("--out") + 1])
    assert report(argv) == 0
    return out.read_text()


def test_the_command_names_experiments_not_the_whole_results_folder() -> None:
    args = documented_command()
    sources = [a for a in args if not a.startswith("-")][:-1]  # the last is --out's value
    assert sources and all(s.startswith("results/") and s != "results/" for s in sources)
    assert args[args.index("--out") + 1] == "docs/results.md"


def test_make_results_runs_the_documented_command() -> None:
    """``make results`` (its ``RESULTS`` line: the one line to change to report another
    experiment) makes the page with the command on its first line."""
    (line,) = [line for line in (REPO_ROOT / "Makefile").read_text().splitlines()
               if line.startswith("RESULTS := ")]
    experiments = line.removeprefix("RESULTS := ").split()
    assert documented_command() == [*(f"results/{e}" for e in experiments),
                                    "--out", "docs/results.md"]


def test_the_committed_records_give_the_committed_page(
        checkout: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    made = tables(checkout, monkeypatch)
    assert without_gallery(made) == without_gallery(PAGE.read_text()), \
        "docs/results.md is not what its first line makes: run that command again"


def test_a_users_run_in_results_leaves_the_page_unchanged(
        checkout: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    before = tables(checkout, monkeypatch)
    user = Store(checkout)  # its records go to <checkout>/results, as a user's run does
    assert user.app(*SMOKE, "method=uniform", "budget=2") == 0
    (mine,) = [r for r in find(checkout / "results") if r.meta["experiment"] == "codesign"]
    assert mine.meta["status"] == "FINISHED"
    assert tables(checkout, monkeypatch) == before
    everything = tables(checkout, monkeypatch, "results", "--out", "everything.md")
    assert "protocol rapid" in everything, "the whole folder reports the user's run"


README_SETUP = "task set quick, protocol fast, budget 200"  # the README's tables


def test_the_readme_tables_are_the_records_at_budget_200(checkout: Path) -> None:
    readme = (REPO_ROOT / "README.md").read_text()
    collection = from_records([checkout / s for s in documented_command()
                               if s.startswith("results/")])
    (runs,) = [group for label, group in split_setups(collection.results)
               if label == README_SETUP]
    for name, table in (("table1", table1(runs)), ("table2", table2(runs))):
        block = readme.split(f"<!-- {name} -->\n", 1)[1].split(f"\n<!-- /{name} -->", 1)[0]
        assert table is not None and block == to_summary_markdown(table), \
            f"README.md's {name} is not what the records give (tables.to_summary_markdown)"
