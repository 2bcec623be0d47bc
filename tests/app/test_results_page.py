"""docs/results.md and README's summary tables are made by the command on the page's first
line, from the experiments that command names: the committed records give the committed
text, and a user's own run in ``results/`` changes nothing of it."""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path

import pytest

from codesign.report.cli import main as report
from codesign.report.collect import from_records
from codesign.report.tables import fill_summaries, split_setups
from codesign.results.record import find

from .conftest import SMOKE, Store

REPO_ROOT = Path(__file__).resolve().parents[2]  # the checkout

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
    """A folder holding a copy of the experiments the command reports, as ``results/``,
    and of the README whose tables it rewrites."""
    root = tmp_path_factory.mktemp("checkout")
    for source in documented_command():
        if not source.startswith("-") and (REPO_ROOT / source).is_dir():
            shutil.copytree(REPO_ROOT / source, root / source)
    shutil.copy(REPO_ROOT / "README.md", root / "README.md")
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
    sources = [a for a in args if not a.startswith("-")][:-2]  # the last: --out's, --readme's
    assert sources and all(s.startswith("results/") and s != "results/" for s in sources)
    assert args[args.index("--out") + 1] == "docs/results.md"
    assert args[args.index("--readme") + 1] == "README.md"


def test_make_results_runs_the_documented_command() -> None:
    """``make results`` (its ``RESULTS`` line: the one line to change to report another
    experiment) makes the page with the command on its first line."""
    (line,) = [line for line in (REPO_ROOT / "Makefile").read_text().splitlines()
               if line.startswith("RESULTS := ")]
    experiments = line.removeprefix("RESULTS := ").split()
    assert documented_command() == [*(f"results/{e}" for e in experiments),
                                    "--out", "docs/results.md", "--readme", "README.md"]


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


def test_the_committed_records_give_the_readme_tables(
        checkout: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    tables(checkout, monkeypatch)
    readme = (checkout / "README.md").read_text()
    assert "<!-- table1: task set quick, protocol fast, budget 200 -->" in readme
    assert readme == (REPO_ROOT / "README.md").read_text(), \
        "README.md's tables are not what the records give: run make results"


def test_a_summary_block_of_a_setup_the_runs_lack_is_named_in_one_line(
        checkout: Path) -> None:
    groups = split_setups(from_records(checkout / "results" / "table1").results)
    stale = ("intro\n<!-- table1: task set quick, protocol fast, budget 200 -->\nold\n"
             "<!-- /table1 -->\nend")
    filled = fill_summaries(stale, groups)
    assert filled.startswith("intro\n") and filled.endswith("\nend") and "\nold\n" not in filled
    assert fill_summaries(filled, groups) == filled
    with pytest.raises(LookupError, match=r"the table2 block names the setup 'task set huge, "
                                          r"protocol fast, budget 9'; the runs have 'task set"):
        fill_summaries("<!-- table2: task set huge, protocol fast, budget 9 -->\n\n"
                       "<!-- /table2 -->", groups)
    with pytest.raises(LookupError, match="no summary block"):
        fill_summaries("no tables here", groups)


def test_a_readme_without_blocks_fails_in_one_line_after_the_page_is_written(
        checkout: Path, tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    readme = tmp_path / "notes.md"
    readme.write_text("no tables here\n")
    out = tmp_path / "page.md"
    argv = [str(checkout / "results" / "table1"), "--out", str(out), "--readme", str(readme),
            "--no-gallery", "--no-mlflow"]
    assert report(argv) == 1
    error = capsys.readouterr().err.strip()
    assert error == (f"codesign.report: error: {readme}: no summary block (<!-- table1: "
                     "<setup> -->, its table, <!-- /table1 -->; or table2) (the report is "
                     "written)")
    assert "## What the runs say" in out.read_text()
    assert readme.read_text() == "no tables here\n"
