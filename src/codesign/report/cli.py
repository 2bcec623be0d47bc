"""``python -m codesign.report [SOURCE ...] [--seeds 0,1,2] [--out FILE.md] [--readme FILE.md]``.

SOURCE is a folder of run records (``results/``, the default, or ``results/table1``),
an MLflow experiment name (``table1``) or a sweep folder
(``multirun/2024-05-01/12-00-00``). The tables (Table 1 and 2, the same per complexity
class, a Welch t interval for each ordering the paper claims and the seeds each would
need at the spread measured, each Table 1 row paired by seed against the best of the
project's methods) are printed and written as markdown with a convergence PNG
per table and a PNG per class table beside it, and a gallery of each row's best hand in
``<out stem>-gallery/`` (the rows of each setup's largest budget); the table PNGs beside
the markdown and the hands in the gallery that an earlier report left and this one no
longer draws are removed. The report writes every line of the markdown file, its first
line the command that made it, so the same command on the same records gives the same
bytes. With ``--readme`` the summary blocks of that file (``tables.SUMMARY_BLOCK``:
``<!-- table1: <setup> -->`` ... ``<!-- /table1 -->``, or ``table2``) are rewritten from the
same runs and the rest of it is left as it is. The runs of an MLflow store also get a
report run in their experiment (records have no store: none is logged).
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from mlflow.tracking import MlflowClient

from codesign.app.tracking import ROLE_TAG, default_uri
from codesign.project import project_root
from codesign.report import gallery, pace, stats, summary
from codesign.report.collect import (
    Collection,
    LeftOut,
    RunResult,
    from_experiments,
    from_records,
    from_sweep,
)
from codesign.report.plot import write_classes, write_convergence
from codesign.report.standing import standing_markdown
from codesign.report.tables import (
    Table,
    by_class,
    by_training,
    fill_summaries,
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
CLASS_NOTE = ("Per complexity class: the same best designs' success on the novel objects "
              "of each class (the paper's Fig. 4b); the record keeps each novel task's class "
              "(from its display mesh's vertex count: low < 5000 <= medium <= 7000 < high) and "
              "the best design's success per class, so nothing is derived here.")
TRAINING_NOTE = ("What the search saw of the same best designs: the training score it "
                 "maximized (mean task reward - 0.1 x cost, on the task set's training tasks) "
                 "and their success on those tasks, beside their success on novel objects. "
                 "The score is dense where success is binary (a trial shaken out partway keeps "
                 "the reward of the steps it held; self-collision costs reward in every grasp "
                 "step, docs/world.md), so a method can lead on score and trail on success.")
STATS_NOTE = (f"Each claim of the paper against our runs: the difference in means between "
              f"the runs of the side it says is better and the other (success on novel "
              f"objects; for cost, how much cheaper), with a {stats.LEVEL:.0%} Welch t "
              f"interval (each side's own variance over its seeds), and paired by seed: "
              f"the mean over the seeds both sides ran of the per-seed difference, with a "
              f"{stats.LEVEL:.0%} t interval (seeds - 1 degrees of freedom). A seed fixes "
              f"every trial's perturbations and the initial designs of all its runs, so "
              f"pairing removes what the seeds share. \"holds\" where an interval is above "
              f"0, \"reversed\" below, \"not resolved\" where it contains 0. The paired "
              f"verdict is the primary one from budget 200 on (fixed before any budget-200 "
              f"run finished); at budget 100 the Welch one was, and the paired one is "
              f"exploratory there. Each claim is tested on its own there; beside it, the "
              f"paired t test's two-sided p and that p adjusted by Holm's step-down over "
              f"the claims of the table with 2 or more paired seeds, whose verdict keeps "
              f"the chance of any false verdict among them at {1 - stats.LEVEL:.0%}.")
RIVALS_NOTE = ("Each Table 1 row against the best row of the project's own methods (the "
               "highest mean novel success; TPE and NGOpt, the peers from Optuna and "
               "Nevergrad, are never the reference), paired by seed: the mean over the seeds "
               "both ran of the row's value minus the reference's, with a "
               f"{stats.LEVEL:.0%} t interval (seeds - 1 degrees of freedom), for novel "
               "success and for the training score the search maximized. \"ahead\" where "
               "the novel-success interval is above 0, \"behind\" below, \"not resolved\" "
               "where it contains 0.")
SELECTION_NOTE = ("The tables above report the design of highest training score, as the paper "
                  "does (runs made with `best_by=success` have tables of their own and are "
                  "not paired here). `python -m codesign.results retest --select success` "
                  "tries, for each finished record, the design of highest training success "
                  "instead (ties: the higher score) on the same novel objects, with the run's "
                  "protocol and seed; "
                  "the difference is paired run by run (success - score), with a "
                  f"{stats.LEVEL:.0%} t interval of its mean over the runs. Runs "
                  "without that retest are left out here.")
PACE_NOTE = ("Seconds per design as the runs measured them, CPU seconds where a design "
             "measured them and wall seconds where it did not (Measured says which; wall "
             "seconds grow with the load the machine had): the optimizer's ask and the "
             "simulation of the training tasks, one core per run, the final novel-object "
             "trials not included; the core-hours of the timed designs, and what "
             f"{pace.PLANNED_SEEDS} seeds at budget {pace.PLANNED_BUDGET} of each row would "
             "take at its median: the campaign's planning figure. A row's pace follows the "
             "hands its search visits (bigger hands simulate slower), so it moves with the "
             "method and the seed. Rows without a timed design (runs made before designs "
             "were timed) are left out; All plans the sum of the rows shown.")
SPEND_NOTE = ("Per row of the setups at the largest budget (free finger counts), each "
              "run's core-hours (its training evaluations and re-scores, the final "
              "novel-object trials not included) against its best design's success on novel "
              "objects: the setup that reaches a good hand soonest is up and to the left. "
              "CPU: every run measured its CPU time (which other load inflates far less than "
              "wall time, though not to nothing); wall: none did, and wall seconds grow with "
              "the load the machine had (a row with any wall time is drawn hollow).")
SPEND_IMAGE = "spend"
STANDING_NOTE = ("Every run gathered, finished or not, per setup: the novel-object success "
                 "of each finished run's best design (in brackets, that of its design of "
                 "highest training success where `python -m codesign.results retest --select "
                 "success` tried another design), or the evaluations an unfinished run has "
                 "made of its budget; `-`: no run of that seed.")
LEFT_OUT_NOTE = ("Runs started and not finished (KILLED: stopped before their budget, at a "
                 "deadline or by an interrupt; RUNNING: running now, or a process that died: "
                 "its record says so until it is resumed; FAILED: an error), and finished runs "
                 "that tested nothing (every design rejected). `python -m codesign.campaign` "
                 "with the sweep's overrides continues them; `python -m codesign.results list` "
                 "gives each record's reason for stopping.")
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
        return from_records(folders)
    parts = [from_sweep(f) for f in folders]
    if len({p.uri for p in parts}) > 1:
        raise LookupError("the sweep folders used several tracking stores")
    return Collection(tuple(r for p in parts for r in p.results),
                      tuple(s for p in parts for s in p.left_out), parts[0].uri)


def default_out(sources: list[str]) -> Path:
    """``<sweep>/report/results.md`` for one sweep folder, else (records too: ``results/``
    holds records only) ``outputs/reports/<names>/results.md``."""
    if len(sources) == 1 and Path(sources[0]).is_dir() and not _has_records(Path(sources[0])):
        return Path(sources[0]) / "report" / "results.md"
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", "+".join(sources))
    return project_root() / "outputs" / "reports" / name / "results.md"


def stale_images(out: Path, earlier: str, written: Sequence[Path]) -> list[Path]:
    """The PNGs beside ``out`` that its ``earlier`` text links, named ``<out stem>-*.png``,
    that this report did not write again (a table renamed or gone). Pictures of other
    reports are not stale."""
    generated = earlier
    pattern = re.compile(rf"\]\(({re.escape(out.stem)}-[^/()]+\.png)\)")
    kept = {p.name for p in written}
    return [out.with_name(name) for name in dict.fromkeys(pattern.findall(generated))
            if name not in kept and out.with_name(name).is_file()]


Claims = tuple[str, list[stats.Comparison], str]  # title, comparisons, seeds section or ""


def seeds_section(results: list[RunResult]) -> str:
    """One setup's resolution over seeds against the paper's gaps (markdown), or ""."""
    res = stats.resolution(results)
    return stats.resolution_markdown(res, stats.paper_gaps(results)) if res else ""


def markdown(groups: list[tuple[str, list[RunResult]]], tables: list[Table],
             class_tables: list[Table], training_tables: list[Table], claims: list[Claims],
             rivals: list[tuple[str, list[stats.Rival]]],
             choices: list[tuple[str, list[stats.Selection]]],
             costs: list[tuple[str, list[pace.Pace]]], spends: list[pace.Spend],
             collection: Collection, images: dict[str, Path], gallery_section: str,
             command: str) -> str:
    """The report: the command, what the runs say, the tables with their PNGs, the claims,
    the rows against the best method, the gallery (may be "")."""
    results = collection.results
    where = "run records" if collection.records else f"runs of the tracking store " \
                                                      f"`{collection.uri}`"
    lines = [f"Made by `{command}` from {len(results) + len(collection.left_out)} {where}; "
             "run it again rather than editing this page.", "", "# Results", "",
             f"Setup: {setup_line(results)}.", "", NOTE, "",
             summary.to_markdown(groups, [c for _, c, _ in claims]), ""]
    for table in tables:
        lines += [to_markdown(table), "", f"![{table.title}]({images[table.name].name})", ""]
    lines += ["## Per complexity class", "", CLASS_NOTE, ""]
    for table in class_tables:
        lines += [to_markdown(table), "", f"![{table.title}]({images[table.name].name})", ""]
    lines += ["## What the search saw", "", TRAINING_NOTE, ""]
    for table in training_tables:
        lines += [to_markdown(table), ""]
    lines += ["## The paper's orderings, tested", "", STATS_NOTE, ""]
    for title, comparisons, seeds in claims:
        lines += [stats.to_markdown(comparisons, title) if comparisons
                  else f"### {title}\n\nNo claim has runs on both of its sides.", ""]
        lines += [seeds, ""] if seeds else []
    if any(rows for _, rows in rivals):
        lines += ["## Against the best method", "", RIVALS_NOTE, ""]
        for title, rows in rivals:
            lines += [f"### {title}", "", stats.rivals_markdown(rows), ""] if rows else []
    if any(rows for _, rows in choices):
        lines += ["## Choosing the best design: by score or by training success", "",
                  SELECTION_NOTE, ""]
        for title, rows in choices:
            lines += [f"### {title}", "", stats.selection_markdown(rows), ""] if rows else []
    if any(rows for _, rows in costs):
        lines += ["## What the runs cost", "", PACE_NOTE, ""]
        for title, rows in costs:
            lines += [f"### {title}", "", pace.pace_markdown(rows), ""] if rows else []
    if spends:
        lines += ["### Cost against quality", "", SPEND_NOTE, "", pace.spend_markdown(spends), "",
                  f"![Novel success against core-hours]({images[SPEND_IMAGE].name})", ""]
    if gallery_section:
        lines += [gallery_section]
    lines += ["## Where the runs stand", "", STANDING_NOTE, "",
              standing_markdown(results, collection.left_out), ""]
    if collection.left_out:
        lines += ["### Runs not in the tables", "", LEFT_OUT_NOTE, "",
                  left_out_markdown(collection.left_out), ""]
    return "\n".join(lines)


def left_out_markdown(runs: Sequence[LeftOut]) -> str:
    """The runs the tables leave out, one row each (markdown)."""
    lines = ["| Run | Experiment | Evaluations | Status | Run id |", "|" + " --- |" * 5]
    lines += [f"| {r.name} | {r.experiment} | {r.evaluations} of {r.budget} | {r.status} | "
              f"`{r.run_id}` |" for r in runs]
    return "\n".join(lines)


def log_report(collection: Collection, tables: list[Table], files: list[Path], name: str,
               gallery_folder: Path | None) -> str:
    """A report run in the runs' (first) experiment: the files (and the gallery's folder as
    ``gallery/``), and each row's means as metrics."""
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
    if gallery_folder is not None:
        client.log_artifacts(run_id, str(gallery_folder), "gallery")
    client.set_terminated(run_id)
    return run_id


def largest_budgets(tables: list[Table], groups: list[tuple[str, list[RunResult]]]
                    ) -> list[Table]:
    """The tables of each setup's largest budget (the same task set, protocol, rule and
    variant at a smaller budget is left out): what the gallery draws."""
    if len(groups) == 1:
        return tables
    setup = {label: (r.taskset, r.protocol, r.best_by, r.variant)
             for label, runs in groups for r in runs[:1]}
    largest = {}
    for label, runs in groups:
        key = setup[label]
        if key not in largest or runs[0].budget > largest[key][1]:
            largest[key] = (label, runs[0].budget)
    kept = {f"({label})" for label, _ in largest.values()}
    return [t for t in tables if any(t.title.endswith(k) for k in kept)]


def seed_list(text: str) -> frozenset[int]:
    """``--seeds``' value (``0,1,2``) as a set of seeds; argparse turns the ValueError of
    anything else into one line that says what is allowed."""
    try:
        seeds = frozenset(int(part) for part in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a list of seeds; give integers joined by commas, e.g. 0,1,2"
        ) from None
    return seeds


def of_seeds(collection: Collection, seeds: frozenset[int] | None) -> Collection:
    """The runs of ``collection`` (usable and left out) with a seed in ``seeds``; all of
    them when ``seeds`` is None."""
    if seeds is None:
        return collection
    return replace(collection, results=tuple(r for r in collection.results if r.seed in seeds),
                   left_out=tuple(r for r in collection.left_out if r.seed in seeds))


def main(argv: list[str] | None = None) -> int:
    """Print, write and log the tables; 1 when there is nothing to report."""
    parser = argparse.ArgumentParser(prog="python -m codesign.report", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("sources", nargs="*", default=[str(project_root() / "results")],
                        help="record folders (default: results/), MLflow experiment names "
                             "or sweep folders")
    parser.add_argument("--tracking-uri", default=None,
                        help="for experiment names (default: the repository's mlflow.db)")
    parser.add_argument("--filter", default="", help="MLflow filter on the experiments' runs, "
                        "e.g. \"tags.taskset = 'quick'\"")
    parser.add_argument("--seeds", type=seed_list, default=None, metavar="0,1,2",
                        help="report only the runs of these seeds (default: every seed)")
    parser.add_argument("--out", type=Path, default=None, help="the markdown file to write")
    parser.add_argument("--readme", type=Path, default=None, metavar="FILE.md",
                        help="also rewrite the table1/table2 summary blocks of this file")
    parser.add_argument("--no-mlflow", action="store_true", help="do not log a report run")
    parser.add_argument("--no-gallery", action="store_true",
                        help="do not render the best hands (PyBullet: a still and a grasp of "
                             "each type per row, seconds each)")
    args = parser.parse_args(argv)
    try:
        collection = of_seeds(collect(args.sources, args.tracking_uri or default_uri(),
                                      args.filter), args.seeds)
    except LookupError as err:
        print(f"codesign.report: error: {err}", file=sys.stderr)
        return 1
    groups = split_setups(collection.results)
    tables = [t if len(groups) == 1 else for_setup(t, label)
              for label, group in groups for t in (table1(group), table2(group)) if t]
    if not tables:
        seeds = "" if args.seeds is None else \
            f" of seeds {', '.join(map(str, sorted(args.seeds)))}"
        print(f"codesign.report: error: no finished runs{seeds} to report in "
              f"{', '.join(args.sources)} ({len(collection.left_out)} left out)", file=sys.stderr)
        return 1
    class_tables = [by_class(t) for t in tables]
    training_tables = [by_training(t) for t in tables]
    claims = [(f"Orderings{'' if len(groups) == 1 else f' ({label})'}", stats.paper_claims(group),
               seeds_section(group)) for label, group in groups]
    rivals = [(f"Against the best method{'' if len(groups) == 1 else f' ({label})'}",
               stats.against_best(group)) for label, group in groups]
    choices = [(f"Choice of the best design{'' if len(groups) == 1 else f' ({label})'}",
                stats.selections(group)) for label, group in groups]
    costs = [(f"Pace{'' if len(groups) == 1 else f' ({label})'}", pace.paces(group))
             for label, group in groups]
    spends = pace.spends(groups)
    out = (args.out or default_out(args.sources)).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    images = {t.name: write_convergence(t, out.with_name(f"{out.stem}-{t.name}.png"))
              for t in tables}
    images |= {t.name: write_classes(t, out.with_name(f"{out.stem}-{t.name}.png"))
               for t in class_tables}
    if spends:
        images[SPEND_IMAGE] = pace.write_spend(spends, out.with_name(f"{out.stem}-spend.png"))
    gallery_folder = None if args.no_gallery else out.with_name(f"{out.stem}-gallery")
    entries = [] if gallery_folder is None else gallery.write_gallery(
        largest_budgets(tables, groups), collection.uri, gallery_folder)
    command = shlex.join(["python", "-m", "codesign.report", *(argv or sys.argv[1:])])
    section = gallery.to_markdown(entries, out) if entries else ""
    earlier = out.read_text() if out.is_file() else ""
    stale = stale_images(out, earlier, list(images.values()))
    out.write_text(markdown(groups, tables, class_tables, training_tables, claims, rivals,
                            choices, costs, spends, collection, images, section, command))
    for path in stale:
        path.unlink()
    print(f"Setup: {setup_line(collection.results)}\n")
    for table in [*tables, *class_tables, *training_tables]:
        print(to_text(table), end="\n\n")
    for title, comparisons, seeds in claims:
        print(stats.to_text(comparisons, title), end="\n\n")
        if seeds:
            print(seeds, end="\n\n")
    for title, rows in rivals:
        if rows:
            print(f"{title}\n{stats.rivals_markdown(rows)}", end="\n\n")
    for title, rows in choices:
        if rows:
            print(f"{title}\n{stats.selection_markdown(rows)}", end="\n\n")
    for title, rows in costs:
        if rows:
            print(f"{title}\n{pace.pace_markdown(rows)}", end="\n\n")
    if spends:
        print(f"Cost against quality\n{pace.spend_markdown(spends)}", end="\n\n")
    print(f"Where the runs stand\n{standing_markdown(collection.results, collection.left_out)}",
          end="\n\n")
    if collection.left_out:
        print(f"Runs not in the tables\n{left_out_markdown(collection.left_out)}", end="\n\n")
    drawn = f" and {len(entries)} hands in {out.stem}-gallery/" if entries else ""
    print(f"wrote {out}, {', '.join(p.name for p in images.values())}{drawn}")
    if not args.no_mlflow and not collection.records:
        with tempfile.TemporaryDirectory() as tmp:
            csvs = [Path(tmp) / f"{t.name}.csv" for t in [*tables, *class_tables]]
            for path, table in zip(csvs, [*tables, *class_tables], strict=True):
                path.write_text(to_csv(table))
            name = "+".join(Path(s).name or s for s in args.sources)
            run_id = log_report(collection, [*tables, *class_tables],
                                [out, *images.values(), *csvs], name, gallery_folder)
        print(f"logged report run {run_id}")
    if args.readme is not None:
        try:
            text = args.readme.read_text()
            args.readme.write_text(fill_summaries(text, groups))
        except (OSError, LookupError) as err:
            print(f"codesign.report: error: {args.readme}: {err} (the report is written)",
                  file=sys.stderr)
            return 1
        print(f"rewrote the summary blocks of {args.readme}")
    return 0
