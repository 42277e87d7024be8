"""``icpi repair RUN``: a results file that two writers filled, made resumable again.

Before runs took the folder's lock (:mod:`icpi.experiments.locks`), two runs into one folder
could both append to ``results.jsonl``; every later resume and report then refuses the folder
(an episode with duplicated iterations). `repair_run` keeps, of every (task, method, model,
instance, iteration), the first record in the file, and moves aside, into
``results.moved-<UTC time>.jsonl`` beside it, byte for byte, the records that repeat one, and
those an episode cannot be resumed from: after a gap in its iterations, or after a failed
iteration (which ends an episode), and a cut-off last line. The kept lines stay in their
order and bytes; the file is replaced atomically, under the folder's lock. Nothing is
deleted.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from icpi.errors import write_atomically
from icpi.experiments.locks import run_lock
from icpi.experiments.store import RESULTS_FILE, StoreError, check_record, episode_key, parse_line


@dataclass(frozen=True)
class Repaired:
    """What `repair_run` did."""

    results: Path
    read: int
    kept: int
    duplicates: int
    after_gap: int
    #: the file the moved records went to, None when nothing was moved
    moved_to: Path | None
    #: whether a cut-off last line (a run killed while writing it) was moved too
    cut_off: bool = False

    @property
    def summary(self) -> str:
        if self.moved_to is None:
            return f"nothing to repair: {self.results} holds {self.read} records, each once"
        cut = " and a cut-off last line" if self.cut_off else ""
        return (
            f"{self.results}: read {self.read} records, kept {self.kept} (the first of each "
            f"iteration), moved {self.duplicates} duplicate(s) and {self.after_gap} record(s) "
            f"after a gap or a failed iteration{cut} to {self.moved_to}; resume with: icpi "
            f"benchmark --out {self.results.parent} (or the same icpi improve)"
        )


def repair_run(folder: str | Path) -> Repaired:
    """Repair the results of run folder `folder` (see the module docstring)."""
    folder = Path(folder)
    results = folder / RESULTS_FILE
    if not results.is_file():
        raise StoreError(f"no results at {folder}: expected a run folder holding {RESULTS_FILE}")
    with run_lock(folder):
        return _repair(results)


def _repair(results: Path) -> Repaired:
    data = results.read_bytes()
    lines = data.split(b"\n")
    moved: list[bytes] = []
    cut_off = bool(lines) and lines[-1] != b""
    if lines:
        last = lines.pop()
        if cut_off:  # never a record (a reader drops it too): moved aside with the rest
            moved.append(last)
    seen: set[tuple] = set()
    kept: list[tuple[int, bytes, dict]] = []
    duplicates = 0
    for number, raw in enumerate(lines, start=1):
        try:
            record = check_record(f"{results}: line {number}", parse_line(raw))
        except (ValueError, RecursionError):
            raise StoreError(
                f"{results}: line {number} is not a JSON record; the file is corrupted (repair "
                "fixes duplicated records, not damaged lines)"
            ) from None
        key = (*episode_key(record), int(record["iteration"]))
        if key in seen:
            duplicates += 1
            moved.append(raw)
            continue
        seen.add(key)
        kept.append((number, raw, record))
    # an episode resumes from iterations 0..n, none after a failed one
    by_episode: dict[tuple, list[tuple[int, bytes, dict]]] = {}
    for entry in kept:
        by_episode.setdefault(episode_key(entry[2]), []).append(entry)
    cut: set[int] = set()
    for entries in by_episode.values():
        entries.sort(key=lambda e: int(e[2]["iteration"]))
        for expected, (_, _, record) in enumerate(entries):
            ended = expected > 0 and entries[expected - 1][2]["failed"]
            if int(record["iteration"]) != expected or ended:
                cut.update(n for n, _, _ in entries[expected:])
                break
    after_gap = len(cut)
    moved += [raw for number, raw, _ in kept if number in cut]
    survivors = [raw for number, raw, _ in kept if number not in cut]
    if not moved:
        return Repaired(results, len(lines), len(survivors), 0, 0, None)
    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    aside = results.with_name(f"results.moved-{stamp}.jsonl")
    n = 1
    while aside.exists():
        n += 1
        aside = results.with_name(f"results.moved-{stamp}-{n}.jsonl")
    write_atomically(aside, b"".join(raw + b"\n" for raw in moved),
                     kept=f"{results} is unchanged")  # fmt: skip
    write_atomically(
        results,
        b"".join(raw + b"\n" for raw in survivors),
        kept=f"{results} is unchanged; the records to move are also in {aside}",
    )
    return Repaired(results, len(lines), len(survivors), duplicates, after_gap, aside, cut_off)
