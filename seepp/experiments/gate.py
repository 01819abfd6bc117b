"""CI's gate: the pipeline's metrics against a committed baseline, rules that can fail, and the
committed `dvc.lock` against the committed code.

`.ci/baseline.json` holds every value of the metric files `dvc.yaml` declares, from a real run
of the ci profile (`seepp check --update` writes it, with the commit it ran at), so `seepp
check` after `seepp repro --profile ci` prints what moved (timings left out), like `dvc
metrics diff`. `.ci/floors.yaml` holds the rules, each of which fails the check when broken:
- `exact`: values that must equal the baseline's (the rendered data's content hash: rendering
  is deterministic, so any change to it must come with a new baseline);
- `ci`: learning floors for the run just made: a number (the value must reach it), or
  `{max: X}`, `{below: OTHER_KEY, by: F}` (at most (1 - F) times the other value), or
  `{at_most: OTHER_KEY, margin: M}` (no more than M above the other value: the other is non-inferior);
- `tolerance`: how far a metric of the run may fall (`drop`) or rise (`rise`) from the
  baseline's; keys may be shell patterns (`clean.board.*.both`);
- `committed`: floors for the default-profile results as committed (read from HEAD).
And whatever the rules say, the committed dvc.lock must match the committed tree: every code
dependency and param it records has the hash and value the tree has, so the committed
metrics can only have come from the committed code.
"""

from __future__ import annotations

import fnmatch
import hashlib
import json
from pathlib import Path

import yaml

from seepp.core.errors import SeeppError
from seepp.core.files import about_path, merge_metrics
from seepp.core.numbers import flatten
from seepp.experiments.deps import OWN_PIPELINES, PIPELINE, output_paths
from seepp.report.runs import git

BASELINE = Path(".ci/baseline.json")
FLOORS = Path(".ci/floors.yaml")
TIMING_KEYS = ("seconds", "per_second")  # a key ending so is a timing: machine noise, not a result
CODE_DEPS = ("seepp/", "stages/")  # the lock's dependencies that live in git (data deps need the data)


def metric_files(root: Path, revision: str | None = None) -> list[str]:
    """The detailed metric files, in stage order: each a stage's output written by write_metrics (its
    sidecar, about_path, an output beside it). `dvc metrics show` reads only the headline, made from them."""
    text = (root / "dvc.yaml").read_text() if revision is None else git(root, "show", f"{revision}:dvc.yaml").stdout
    files = []
    for stage in yaml.safe_load(text)["stages"].values():
        written = output_paths(stage, ("outs", "metrics"))
        files += [name for name in written if about_path(name).as_posix() in written]
    return files


def values(tree) -> dict[str, float | str]:
    """Every number and string of a JSON tree, by its dotted path (list items by index)."""
    return {name: value for name, value in flatten(tree, into_lists=True).items()
            if isinstance(value, int | float | str) and not isinstance(value, bool)}


def is_number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def read_metrics(root: Path, revision: str | None = None) -> dict[str, dict[str, float | str]]:
    """file -> dotted key -> value, from the working tree or (revision) from git."""
    def read(name: str) -> str | None:
        if revision is None:
            return (root / name).read_text() if (root / name).is_file() else None
        shown = git(root, "show", f"{revision}:{name}")
        return shown.stdout.decode() if shown.returncode == 0 else None

    metrics = {}
    for name in metric_files(root, revision):
        text, about = read(name), read(about_path(name).as_posix())  # the sidecar's words are checked too
        if text is not None:
            metrics[name] = values(merge_metrics(json.loads(text), json.loads(about) if about else None))
    return metrics


def diff(old: dict, new: dict) -> list[dict]:
    """The numbers that moved (or appeared, or went), timings left out: file, key, old, new, change."""
    rows = []
    for name in sorted(set(old) | set(new)):
        before, after = old.get(name, {}), new.get(name, {})
        for key in sorted(set(before) | set(after)):
            a, b = before.get(key), after.get(key)
            if key.endswith(TIMING_KEYS) or isinstance(a, str) or isinstance(b, str) or a == b:
                continue
            rows.append({"file": name, "key": key, "old": a, "new": b,
                         "change": round(b - a, 6) if a is not None and b is not None else None})
    return rows


def moved_summary(moved: list[dict]) -> list[str]:
    """`diff`'s rows in a line per metrics file: how many moved, appeared or went, and the one that moved most
    (relative to its baseline), so a CI log shows what changed without hundreds of rows."""
    lines = []
    for name in sorted({row["file"] for row in moved}):
        rows = [row for row in moved if row["file"] == name]
        changed = [row for row in rows if row["change"] is not None]
        parts = [f"{len(changed)} moved"] if changed else []
        parts += [f"{count} {what}" for what, count in (("appeared", sum(row["old"] is None for row in rows)),
                                                       ("went", sum(row["new"] is None for row in rows))) if count]
        line = f"{name}: {', '.join(parts)}"
        if changed:
            most = max(changed, key=lambda row: abs(row["change"]) / max(abs(row["old"]), 1e-12))
            line += f"; most: {most['key']} {most['old']} -> {most['new']}"
        lines.append(line)
    return lines


def _matching(rules: dict, metrics: dict, name: str) -> list[tuple[str, object, object]]:
    """(key, rule, value) for each rule of file `name`; a pattern rule applies to every key it matches."""
    found = []
    for pattern, rule in (rules or {}).get(name, {}).items():
        keys = [k for k in metrics.get(name, {}) if fnmatch.fnmatchcase(k, pattern)] if any(
            c in pattern for c in "*?[") else [pattern]
        found += [(key, rule, metrics.get(name, {}).get(key)) for key in keys] or [(pattern, rule, None)]
    return found


def broken_floors(floors: dict, metrics: dict, where: str) -> list[str]:
    """One line per floor not reached (or metric missing)."""
    broken = []
    for name in floors or {}:
        for key, rule, value in _matching(floors, metrics, name):
            if not is_number(value):
                broken.append(f"{where}: {name} {key} is missing (floor {rule})")
            elif isinstance(rule, dict) and "below" in rule:
                other = metrics[name].get(rule["below"])
                limit = other * (1 - rule.get("by", 0.0)) if is_number(other) else None
                if limit is None or value > limit:
                    broken.append(f"{where}: {name} {key} = {value}, not below {rule['below']} = {other} "
                                  f"by {rule.get('by', 0.0):.0%}")
            elif isinstance(rule, dict) and "at_most" in rule:  # non-inferiority: the other no worse by more than M
                other = metrics[name].get(rule["at_most"])
                if not is_number(other) or value > other + rule.get("margin", 0.0):
                    broken.append(f"{where}: {name} {key} = {value}, above {rule['at_most']} = {other} "
                                  f"by more than its margin {rule.get('margin', 0.0)}")
            elif isinstance(rule, dict) and "max" in rule:
                if value > rule["max"]:
                    broken.append(f"{where}: {name} {key} = {value}, above its ceiling {rule['max']}")
            elif value < rule:
                broken.append(f"{where}: {name} {key} = {value}, below its floor {rule}")
    return broken


def broken_tolerances(tolerances: dict, baseline: dict, metrics: dict) -> list[str]:
    broken = []
    for name in tolerances or {}:
        for key, rule, value in _matching(tolerances, metrics, name):
            old = baseline.get(name, {}).get(key)
            if not is_number(value) or not is_number(old):
                broken.append(f"this run: {name} {key} is missing (baseline {old})")
            elif "drop" in rule and value < old - rule["drop"]:
                broken.append(f"this run: {name} {key} fell from {old} to {value}, "
                              f"more than its tolerance {rule['drop']}")
            elif "rise" in rule and value > old + rule["rise"]:
                broken.append(f"this run: {name} {key} rose from {old} to {value}, "
                              f"more than its tolerance {rule['rise']}")
    return broken


def broken_exact(exact: dict, baseline: dict, metrics: dict) -> list[str]:
    broken = []
    for name, keys in (exact or {}).items():
        for key in keys:
            old, new = baseline.get(name, {}).get(key), metrics.get(name, {}).get(key)
            if old is None or new != old:
                broken.append(f"this run: {name} {key} = {new!r}, the baseline's is {old!r} (it must be equal: "
                              "if the change is meant, `seepp check --update` in the same commit)")
    return broken


def _tree_md5(root: Path, revision: str, path: str) -> str | None:
    """DVC's md5 of a committed file, or of a committed folder (`.dir`: the md5 of its sorted listing)."""
    kind = git(root, "cat-file", "-t", f"{revision}:{path}").stdout.decode().strip()
    if kind == "blob":
        return hashlib.md5(git(root, "show", f"{revision}:{path}").stdout).hexdigest()
    if kind != "tree":
        return None
    names = git(root, "ls-tree", "-r", "--name-only", revision, "--", path).stdout.decode().splitlines()
    entries = [{"md5": hashlib.md5(git(root, "show", f"{revision}:{name}").stdout).hexdigest(),
                "relpath": name[len(path) + 1:]} for name in names
               if "__pycache__" not in name.split("/") and not name.endswith(".pyc")]  # as .dvcignore says
    entries.sort(key=lambda entry: tuple(entry["relpath"].split("/")))
    return hashlib.md5(json.dumps(entries, sort_keys=True).encode()).hexdigest() + ".dir"


def _declared_params(stage: dict) -> list[tuple[str, str | None]]:
    """A stage's params as (file, dotted key), key None for a whole file (`- FILE:` with no keys)."""
    declared = []
    for item in stage.get("params", []):
        if isinstance(item, str):
            declared.append(("params.yaml", item))
            continue
        for file, keys in item.items():
            declared += [(file, key) for key in keys] if keys else [(file, None)]
    return declared


def _committed_yaml(root: Path, revision: str, path: str):
    shown = git(root, "show", f"{revision}:{path}")
    return yaml.safe_load(shown.stdout) if shown.returncode == 0 else None


def lock_mismatches(root: Path, revision: str = "HEAD") -> list[str]:
    """Where a committed lock file disagrees with the committed tree (dvc.lock, and the lock of each pipeline
    run by name: robustness/dvc.lock): a stage's command, a code dependency's hash, a param's value. Empty
    when every committed result came from the committed code and params."""
    wrong = []
    for pipeline in (PIPELINE, *OWN_PIPELINES):
        stages = _committed_yaml(root, revision, pipeline)
        lock_file = pipeline.replace("dvc.yaml", "dvc.lock")
        if stages is None and pipeline != PIPELINE:
            continue  # a pipeline this revision does not have
        lock = _committed_yaml(root, revision, lock_file)
        if lock is None:
            wrong.append(f"committed results: no {lock_file} at {revision}")
            continue
        wrong += _stage_mismatches(root, revision, lock_file, stages["stages"], lock["stages"])
    return wrong


def _stage_mismatches(root: Path, revision: str, lock_file: str, stages: dict, lock: dict) -> list[str]:
    wrong, files = [], {}
    for name, stage in stages.items():
        if name not in lock:
            wrong.append(f"committed {lock_file}: stage {name} was never run")
            continue
        entry = lock[name]
        if entry.get("cmd") != stage["cmd"]:
            wrong.append(f"committed {lock_file}: {name} ran {entry.get('cmd')!r}, its pipeline says {stage['cmd']!r}")
        recorded = {dep["path"]: dep.get("md5") for dep in entry.get("deps", [])}
        for dep in stage.get("deps", []):
            if not dep.startswith(CODE_DEPS):
                continue
            if dep not in recorded:
                wrong.append(f"committed {lock_file}: {name} has no hash of its dependency {dep}")
            elif recorded[dep] != _tree_md5(root, revision, dep):
                wrong.append(f"committed {lock_file}: {name} ran with another {dep} than the committed one")
        for file, key in _declared_params(stage):
            if file not in files:
                files[file] = _committed_yaml(root, revision, file) or {}
            ran_with = (entry.get("params") or {}).get(file, {})
            if key is None:  # the stage reads the whole file
                if ran_with != files[file]:
                    wrong.append(f"committed {lock_file}: {name} ran with another {file} than the committed one")
                continue
            value = files[file]
            for part in key.split("."):
                value = value.get(part) if isinstance(value, dict) else None
            if ran_with.get(key) != value:
                wrong.append(f"committed {lock_file}: {name} ran with {key} = {ran_with.get(key)!r}, "
                             f"{file} says {value!r}")
    return wrong


def write_baseline(root: Path, path: Path, run: Path | None = None) -> dict:
    """The baseline from the metrics of the ci run in `run` (default: the working tree)."""
    commit = git(root, "rev-parse", "HEAD").stdout.decode().strip()
    baseline = {"written_by": "seepp check --update, after seepp repro --profile ci", "commit": commit,
                "metrics": read_metrics(Path(run or root))}
    path.write_text(json.dumps(baseline, indent=2, sort_keys=True) + "\n")
    return baseline


def check(root: Path, baseline_path: Path, floors_path: Path, run: Path | None = None) -> tuple[list[dict], list[str]]:
    """-> (the diff against the baseline, the broken rules). The ci run's metrics are read from `run`
    (default: the working tree; `./dev.sh test` runs the ci pipeline in a scratch copy), the committed
    results from git at `root`."""
    if not baseline_path.is_file() or not floors_path.is_file():
        raise SeeppError(f"no {baseline_path} or {floors_path}: run the ci profile, then `seepp check --update`")
    if run is not None and not (Path(run) / "dvc.yaml").is_file():
        raise SeeppError(f"--run {run}: no pipeline there (a copy of the repository after `seepp repro --profile ci`)")
    current, baseline = read_metrics(Path(run or root)), json.loads(baseline_path.read_text())["metrics"]
    rules = yaml.safe_load(floors_path.read_text()) or {}
    broken = broken_exact(rules.get("exact"), baseline, current)
    broken += broken_floors(rules.get("ci"), current, "this run")
    broken += broken_tolerances(rules.get("tolerance"), baseline, current)
    broken += broken_floors(rules.get("committed"), read_metrics(root, "HEAD"), "committed results (HEAD)")
    broken += lock_mismatches(root)
    return diff(baseline, current), broken
