"""``python -m codesign.report [SOURCE ...] [--out FILE.md]``.

SOURCE is a folder of run records (``results/``, the default, or ``results/table1``),
an MLflow experiment name (``table1``) or a sweep folder
(``multirun/2024-05-01/12-00-00``). The tables are printed and written as
markdown with a convergence PNG per table beside it; the runs of an MLflow store also
get a report run in their experiment (records have no store: none is logged). Text
below a ``NOTES_MARKER`` line in an existing markdown file (the reader's discussion of
the numbers) is kept when the file is written again.
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
import tempfile
from pathlib import Path

from mlflow.tracking import MlflowClient

from codesign.app.config import REPO_ROOT
from codesign.app.tracking import ROLE_TAG, default_uri
from codesign.report.collect import Collection, from_experiments, from_records, from_sweep
from codesign.report.plot import write_convergence
from codesign.report.tables import (
    Table,
    for_setup,
    setup_line,
    split_setups,
    table1,
    table2,
    to_csv,
    to_markdown,
    to_text,
)
from codesign.results.record import RECORD_FILE

NOTE = ("Ours: the best design of each run (highest training score) tried on the task set's "
        "novel (test) objects; mean ± std over seeds; cost is its morphology cost; runs of "
        "different task sets, protocols or budgets get tables of their own. "
        "Paper: Pan et al., ICRA 2021 (Table 1, costs from its text; Table 2).")
DEFAULT_RECORDS = REPO_ROOT / "results"
NOTES_MARKER = ("<!-- notes: the report keeps what follows this line "
                "when it writes the file again -->")


def _has_records(folder: Path) -> bool:
    return next(folder.rglob(RECORD_FILE), None) is not None


def collect(sources: list[str], uri: str, filter_string: str) -> Collection:
    """Runs of record folders, of sweep folders (paths that exist) or else of experiments
    (names)."""
    folders = [Path(s) for s in sources if Path(s).is_dir()]
    if folders and len(folders) != len(sources):
        raise LookupError("give either folders or experiment names, not both")
    if not folders:
        return from_experiments(sources, uri, filter_string)
    if all(_has_records(f) for f in folders):
        parts = [from_records(f) for f in folders]
        return Collection(tuple(r for p in parts for r in p.results),
                          tuple(s for p in parts for s in p.skipped),
                          ", ".join(p.uri for p in parts), records=True)
    parts = [from_sweep(f) for f in folders]
    if len({p.uri for p in parts}) > 1:
        raise LookupError("the sweep folders used several tracking stores")
    return Collection(tuple(r for p in parts for r in p.results),
                      tuple(s for p in parts for s in p.skipped), parts[0].uri)


def default_out(sources: list[str]) -> Path:
    """``<sweep>/report/results.md`` for one sweep folder, else (records too: ``results/``
    holds records only) ``outputs/reports/<names>/results.md``."""
    if len(sources) == 1 and Path(sources[0]).is_dir() and not _has_records(Path(sources[0])):
        return Path(sources[0]) / "report" / "results.md"
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", "+".join(sources))
    return REPO_ROOT / "outputs" / "reports" / name / "results.md"


def kept_notes(out: Path) -> str:
    """``NOTES_MARKER`` and the text after it in an existing ``out``, else ""."""
    if not out.is_file():
        return ""
    text = out.read_text()
    at = text.find(NOTES_MARKER)
    return "" if at < 0 else text[at:]


def markdown(tables: list[Table], collection: Collection, images: dict[str, Path],
             command: str) -> str:
    results = collection.results
    where = "run records" if collection.records else "tracking store"
    lines = ["# Results", "", f"Made by `{command}` from {len(results)} runs "
             f"({where} `{collection.uri}`).", "",
             f"Setup: {setup_line(results)}.", "", NOTE, ""]
    for table in tables:
        lines += [to_markdown(table), "", f"![{table.title}]({images[table.name].name})", ""]
    if collection.skipped:
        left_out = ", ".join(collection.skipped)
        lines += [f"Left out (unfinished, failed or nothing tested): {left_out}", ""]
    return "\n".join(lines)


def log_report(collection: Collection, tables: list[Table], files: list[Path], name: str) -> str:
    """A report run in the runs' (first) experiment: the files, and each row's means as metrics."""
    client = MlflowClient(tracking_uri=collection.uri)
    run = client.create_run(collection.results[0].experiment_id, run_name=f"report-{name}",
                            tags={ROLE_TAG: "report"})
    run_id = run.info.run_id
    client.log_param(run_id, "setup", setup_line(collection.results)[:6000])
    for table in tables:
        for row in table.rows:
            for column, (mean, _) in row.ours.items():
                client.log_metric(run_id, f"{table.name}/{row.key}/{column}", mean)
    for path in files:
        client.log_artifact(run_id, str(path))
    client.set_terminated(run_id)
    return run_id


def main(argv: list[str] | None = None) -> int:
    """Print, write and log the tables; 1 when there is nothing to report."""
    parser = argparse.ArgumentParser(prog="python -m codesign.report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="*", default=[str(DEFAULT_RECORDS)],
                        help="record folders (default: results/), MLflow experiment names "
                             "or sweep folders")
    parser.add_argument("--tracking-uri", default=None,
                        help="for experiment names (default: the repository's mlflow.db)")
    parser.add_argument("--filter", default="", help="MLflow filter on the experiments' runs, "
                        "e.g. \"tags.taskset = 'quick'\"")
    parser.add_argument("--out", type=Path, default=None, help="the markdown file to write")
    parser.add_argument("--no-mlflow", action="store_true", help="do not log a report run")
    args = parser.parse_args(argv)
    try:
        collection = collect(args.sources, args.tracking_uri or default_uri(), args.filter)
    except LookupError as err:
        print(f"codesign.report: error: {err}", file=sys.stderr)
        return 1
    groups = split_setups(collection.results)
    tables = [t if len(groups) == 1 else for_setup(t, label)
              for label, group in groups for t in (table1(group), table2(group)) if t]
    if not tables:
        print(f"codesign.report: error: no finished runs to report in {', '.join(args.sources)}"
              f" ({len(collection.skipped)} left out)", file=sys.stderr)
        return 1
    out = (args.out or default_out(args.sources)).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    images = {t.name: write_convergence(t, out.with_name(f"{out.stem}-{t.name}.png"))
              for t in tables}
    command = shlex.join(["python", "-m", "codesign.report", *(argv or sys.argv[1:])])
    out.write_text(markdown(tables, collection, images, command) + kept_notes(out))
    print(f"Setup: {setup_line(collection.results)}\n")
    for table in tables:
        print(to_text(table), end="\n\n")
    print(f"wrote {out} and {', '.join(p.name for p in images.values())}")
    if not args.no_mlflow and not collection.records:
        with tempfile.TemporaryDirectory() as tmp:
            csvs = [Path(tmp) / f"{t.name}.csv" for t in tables]
            for path, table in zip(csvs, tables, strict=True):
                path.write_text(to_csv(table))
            name = "+".join(Path(s).name or s for s in args.sources)
            run_id = log_report(collection, tables, [out, *images.values(), *csvs], name)
        print(f"logged report run {run_id}")
    return 0
