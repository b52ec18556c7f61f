"""Results that survive any stop: the journal, the resume and the final file of a study.

A study (a sweep's grid, a sample's designs) is a list of items, each computed by one
call that returns one row of ``DIR/results.csv``; a row is identified by the values of
its key columns. :meth:`Study.run`

1. on ``--resume``, checks that ``DIR``'s record of the study (``sweep.json``,
   ``sample.json``) has the same ``config``, and reads the rows already computed from
   the journal ``DIR/results.partial.csv`` (or from a finished ``results.csv``),
   matching columns by name; a torn last line is dropped;
2. writes the record, rewrites the journal from the rows that survived, and appends
   each new row to it, flushed, as the executor returns it (in any order): a process
   that dies loses nothing; the journal is fsynced at most every ``SYNC_S`` seconds and
   at the end, so a crash of the machine itself loses at most that much work (an fsync
   per row cost 0.3 ms, 7 % of the default sweep);
3. after Ctrl-C or SIGTERM, says how many rows the journal holds and how to finish;
   when every item is done, writes ``results.csv`` atomically, in the items' order,
   and removes the journal.

The caller holds the folder (:func:`railhunt.studies.running.folder_lock`) and chooses the
executor (:func:`railhunt.cli.executor`): anything with ``unordered(fn, calls)``
yielding ``fn(*args)`` per call as results arrive.
"""

from __future__ import annotations

import csv
import io
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from railhunt.model.params import FRICTION_PRESETS, TRACKS, ParameterError, table
from railhunt.studies import running

RESULTS = "results.csv"
PARTIAL = "results.partial.csv"


#: the most items (a sweep's points, a sample's designs) a study may have: their set-up
#: alone takes about 0.8 GB and 7 s at this size, before any is computed
MAX_ITEMS = 1_000_000

#: seconds between fsyncs of the journal while rows arrive (each row is flushed at once)
SYNC_S = 1.0


def _write_synced(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` and flush it to the disk before returning."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())


def atomic_write(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file (never half a file)."""
    atomic_write_all([(path, text)])


def atomic_write_all(files: list[tuple[Path, str]]) -> None:
    """Write every ``(path, text)`` to a temporary file first, then move them all in
    place: a failure while writing leaves none of them changed."""
    tmps = []
    try:
        for path, text in files:
            tmp = path.with_name(path.name + ".tmp")
            tmps.append((tmp, path))
            _write_synced(tmp, text)
    except BaseException:
        for tmp, _ in tmps:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, path in tmps:
        os.replace(tmp, path)


def remove_stale(out: Path, products, keep=()) -> None:
    """Remove the ``products`` of an earlier run in ``out`` (its plots) that are not
    in ``keep`` (made again by this run): none is left beside other results."""
    for name in products:
        if name not in keep:
            (Path(out) / name).unlink(missing_ok=True)


def _staged(path: Path) -> Path:
    """Where a file is made before it is moved to ``path`` (hidden, same extension,
    so that a plot's format still follows it)."""
    return path.with_name(f".{path.stem}.staged{path.suffix}")


def publish(out: Path, texts: list[tuple[str, str]], plots=(), products=()) -> None:
    """Write one run's files into ``out`` together, so that a failure or an
    interruption leaves the folder as it was, never a mix of two runs.

    Each plot (``(name, draw)``: ``draw(path)`` writes it) and each text file (``(name,
    text)``) is made under a hidden name first; then all are moved in place, the texts
    last (the run's record, given last, after everything it describes), with SIGINT
    and SIGTERM held back for those few renames; then the ``products`` of an earlier
    run that this one did not make (its plots, where this run has none) are removed.
    """
    out = Path(out)
    staged: list[tuple[Path, Path]] = []
    try:
        for name, draw in plots:
            staged.append((_staged(out / name), out / name))
            draw(staged[-1][0])
        for name, text in texts:
            staged.append((_staged(out / name), out / name))
            _write_synced(staged[-1][0], text)
        running.check_interrupted()  # a signal whose KeyboardInterrupt was swallowed
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    with running.signals_held():
        for tmp, path in staged:
            os.replace(tmp, path)
        remove_stale(out, products, keep={path.name for _, path in staged})


#: the option that sets each entry of a study's ``config`` (``vary`` and ``dist`` map
#: names to values, ``params`` holds every fixed parameter)
CONFIG_FLAGS = {"vary": "--vary", "dist": "--dist", "n": "--n", "seed": "--seed",
                "design": "--design", "dof": "--dof", "creep": "--creep",
                "equations": "--equations", "contact": "--contact", "track": "--track",
                "speed_range_kmh": "--speed-range",
                "phise_at_R_inf": "phise at R = inf"}
#: differences named in a refused resume's message at most (then "and N more")
SHOWN_DIFFERENCES = 5


def _shown(value, sep: str = ",") -> str:
    """A recorded setting as the command line writes it (``6,14``, ``60000``)."""
    if value is None:
        return "(not recorded)"
    if isinstance(value, float):
        return f"{value:.12g}"
    if isinstance(value, list) and all(not isinstance(v, (list, dict)) for v in value):
        if len(value) > 6:
            return f"{len(value)} values from {_shown(value[0])} to {_shown(value[-1])}"
        return sep.join(_shown(v) for v in value)
    if isinstance(value, (list, dict)):
        return json.dumps(value, separators=(",", ":"))
    return str(value)


def _shown_dist(value) -> str:
    """A sample's recorded ``--dist`` as given, ``KIND:A:B`` (its first three entries)."""
    if isinstance(value, dict) and len(value) >= 3:
        return ":".join(_shown(v) for v in list(value.values())[:3])
    return _shown(value)


def _track_value(track, name: str):
    """The value ``track`` gives parameter ``name`` (None: not a parameter of tracks)."""
    if track not in TRACKS or name not in ("R", "phise"):
        return None
    info = table().get(name)
    value = (TRACKS[track] or {}).get(name, None if info is None else info.default)
    return "inf" if value == float("inf") else value


def _friction_value(friction, name: str):
    """The value the ``--friction`` preset ``friction`` (None: none) gives parameter
    ``name`` (None: a parameter no preset sets)."""
    if name not in FRICTION_PRESETS["dry"]:
        return None
    if friction in FRICTION_PRESETS:
        return FRICTION_PRESETS[friction][name]
    info = table().get(name)
    return None if info is None else info.default


def _profile_differences(old: dict, new: dict) -> list[str]:
    """What differs between two recorded profile contacts (``Parameters.as_dict()``'s
    ``profile``), entry by entry: a profile's points by their digests' first digits
    (the same file name with other contents), the rest as recorded."""
    out = []
    for key in [*new, *(k for k in old if k not in new)]:
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        if key == "sha256" and isinstance(a, dict) and isinstance(b, dict):
            out += [f"the points of the {side.replace('_', ' ')} profile (sha256 "
                    f"{str(a.get(side))[:12]}, not {str(b.get(side))[:12]})"
                    for side in b if a.get(side) != b[side]]
        elif key == "sha256":  # one record has none (made before they were recorded)
            out.append("the profiles' points (their digests "
                       + ("not recorded" if a is None else "recorded") + " then, "
                       + ("not recorded" if b is None else "recorded") + " now)")
        else:
            out.append(f"profile {key} {_shown(a)}, not {_shown(b)}")
    return out


def config_differences(old: dict, new: dict) -> list[str]:
    """What differs between two studies' ``config``, in the terms of the command line,
    the recorded (old) value first: ``Csx = 60000 (--set or --params), not 70000``,
    ``--dof 6,14, not 6``."""
    out = []
    keys = [*new, *(k for k in old if k not in new)]
    for key in keys:
        a, b = old.get(key), new.get(key)
        if a == b:
            continue
        flag = CONFIG_FLAGS.get(key)
        if key in ("vary", "dist") and isinstance(a, dict) and isinstance(b, dict):
            if set(a) != set(b):
                out.append(f"{flag} {', '.join(a)}, not {', '.join(b)}")
            else:
                shown = _shown if key == "vary" else _shown_dist
                out += [f"{n} = {shown(a[n])} ({flag}), not {shown(b[n])}"
                        for n in b if a[n] != b[n]]
        elif key == "params" and isinstance(a, dict) and isinstance(b, dict):
            tracks = old.get("track"), new.get("track")
            frictions = a.get("friction"), b.get("friction")
            for n in b:
                if n not in a or a[n] == b[n]:
                    continue  # absent: varied in one of them (named as --vary)
                if n == "friction":
                    out.append(f"--friction {a[n] or '(none)'}, not {b[n] or '(none)'}")
                    continue
                if frictions[0] != frictions[1] and (a[n], b[n]) == (
                        _friction_value(frictions[0], n), _friction_value(frictions[1], n)):
                    continue  # what the other --friction sets (named as --friction)
                if n == "profile" and isinstance(a[n], dict) and isinstance(b[n], dict):
                    out += _profile_differences(a[n], b[n])
                    continue
                if tracks[0] != tracks[1] and (a[n], b[n]) == (_track_value(tracks[0], n),
                                                               _track_value(tracks[1], n)):
                    continue  # what the other --track sets (named as --track)
                out.append(f"{n} = {_shown(a[n])} (--set or --params), not {_shown(b[n])}")
        elif key == "assumed":
            continue  # follows from params
        elif key == "model_hash":
            a, b = (v[:12] if isinstance(v, str) else _shown(v) for v in (a, b))
            out.append(f"the model hash {a}, not {b} (the model's kernels have changed "
                       "since)")
        else:
            sep = ":" if key == "speed_range_kmh" else ","
            out.append(f"{flag or key} {_shown(a, sep)}, not {_shown(b, sep)}")
    if not out and old != new:  # only what follows from the rest: name it as it is
        out = [f"{k} {_shown(old.get(k))}, not {_shown(new.get(k))}"
               for k in keys if old.get(k) != new.get(k)]
    return out


def csv_text(columns: list[str], rows) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    return buf.getvalue()


def row_key(row: dict, key_columns) -> tuple[str, ...]:
    """The item a results row belongs to: its key columns' text."""
    return tuple(row[c] for c in key_columns)


def read_rows(path: Path, columns: list[str], key_columns,
              kind: str = "study") -> dict[tuple, dict]:
    """Complete rows of an interrupted study (or of a finished one's results.csv), by
    key, with their fields in the order of ``columns``; a torn last line is dropped.
    The file's columns are matched by name (a sweep's ``--vary`` options given in
    another order reuse the saved rows).

    Raises:
        ParameterError: the file's columns are not this study's (its rows cannot be
            reused, and are not silently recomputed).
    """
    done = {}
    if not path.exists():
        return done
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    if lines and not lines[-1].endswith("\n"):
        lines = lines[:-1]  # killed while writing this row
    reader = csv.DictReader(io.StringIO("".join(lines)))
    if reader.fieldnames is None:
        return done
    if sorted(reader.fieldnames) != sorted(columns):
        raise ParameterError(f"--resume: {path} has the columns {','.join(reader.fieldnames)}, "
                             f"not this {kind}'s {','.join(columns)}; its rows cannot be "
                             "reused (drop --resume to start over)")
    for row in reader:
        if None in row.values() or len(row) != len(columns):
            continue
        done[row_key(row, key_columns)] = {c: row[c] for c in columns}
    return done


@dataclass(frozen=True)
class Study:
    """The files of one study in ``out``: ``record`` (the JSON that describes it),
    the journal and ``results.csv`` with ``columns``, rows told apart by
    ``key_columns``; ``unit`` names an item in messages ("point", "design");
    ``products``: the other files made from the rows (a plot), removed with an old
    ``results.csv`` when a new study starts, so none is left beside other results;
    ``compared``: the options outside the record's ``config`` that a resume must also
    share (``--method``: every row made the same way), each with the value a record
    without it was made with."""

    out: Path
    record: str
    columns: list[str]
    key_columns: tuple[str, ...]
    unit: str = "point"
    products: tuple[str, ...] = ()
    compared: dict = field(default_factory=dict)

    @property
    def kind(self) -> str:
        """What the study is called in messages: the record's stem ("sweep", "sample")."""
        return self.record.split(".")[0]

    @property
    def partial(self) -> Path:
        return self.out / PARTIAL

    @property
    def final(self) -> Path:
        return self.out / RESULTS

    def require_record(self) -> None:
        """For ``--resume``, before the folder is touched: the study to resume exists."""
        if not (self.out / self.record).is_file():
            raise ParameterError(f"--resume: no {self.kind} to resume in {self.out} "
                                 f"({self.record} missing)")

    def _check_record(self, spec: dict) -> None:
        try:
            old = json.loads((self.out / self.record).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise ParameterError(f"--resume: no {self.kind} to resume in {self.out} "
                                 f"({self.record} missing or unreadable)") from None
        made = f"--resume: the {self.kind} in {self.out} was made with"
        again = "run the same command as before, or drop --resume"
        if not isinstance(old, dict) or not isinstance(old.get("config"), dict):
            raise ParameterError(f"{made} other settings ({self.record} has no config); "
                                 f"{again}")
        differ = config_differences(old["config"], spec["config"])
        differ += [f"--{key} {_shown(old.get(key, absent))}, not {_shown(spec[key])}"
                   for key, absent in self.compared.items() if old.get(key, absent) != spec[key]]
        if differ:
            more = len(differ) - SHOWN_DIFFERENCES
            shown = differ[:SHOWN_DIFFERENCES] + ([f"and {more} more"] if more > 0 else [])
            raise ParameterError(f"{made} {'; '.join(shown)}; {again}")

    def write_record(self, spec: dict) -> None:
        atomic_write(self.out / self.record, running.json_text(spec, indent=1) + "\n")

    def run(self, spec: dict, items: list[tuple[tuple, tuple]], fn, executor,
            resume: bool, quiet: bool, batch=None,
            received: running.Received | None = None) -> tuple[list[dict] | None, int]:
        """Compute the rows of ``items`` (``(key, args)`` pairs, ``fn(*args)`` giving
        the row of ``key``) that are not saved yet, recording each as it arrives.
        With ``batch``, the pending items are grouped into calls by ``batch(pending)``
        and each ``fn(*call)`` gives a list of rows (recorded as the call ends).
        ``received``: the signals of the caller's :func:`railhunt.studies.running.interruptible`
        block; once one has arrived the run stops as interrupted after the result in
        hand (recorded), even where its KeyboardInterrupt was swallowed on the way (a
        ctypes callback), and an exception other than KeyboardInterrupt raised then is
        taken for the interruption (no traceback).

        Returns:
            ``(rows in the order of items, 0)`` when all are done (results.csv
            written), or ``(None, exit code)`` after an interruption (the journal
            holds every finished row).
        """
        if resume:
            self._check_record(spec)
        running.check_writable(self.out)
        keys = [key for key, _ in items]
        done: dict[tuple, dict] = {}
        if resume:
            done = (read_rows(self.partial, self.columns, self.key_columns, self.kind)
                    or read_rows(self.final, self.columns, self.key_columns, self.kind))
            if not quiet:
                print(f"resuming: {sum(k in done for k in keys)} of {len(items)} "
                      f"{self.unit}s already computed", file=sys.stderr)
        else:
            remove_stale(self.out, (PARTIAL, RESULTS, *self.products))
        self.write_record(spec)
        pending = [(key, args) for key, args in items if key not in done]
        calls = [args for _, args in pending] if batch is None else batch(pending)
        # the journal: rewritten from what survived, then appended row by row
        atomic_write(self.partial, csv_text(self.columns, [done[k] for k in keys if k in done]))
        progress = None
        if not quiet and calls:
            from tqdm import tqdm
            progress = tqdm(total=len(items), initial=len(items) - len(pending), unit=self.unit,
                            file=sys.stderr, desc=self.kind,
                            dynamic_ncols=True)
        interrupted = None
        with open(self.partial, "a", encoding="utf-8", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.columns, lineterminator="\n")
            results = executor.unordered(fn, calls)
            synced = time.monotonic()
            try:
                for result in results:
                    for row in (result if batch is not None else (result,)):
                        writer.writerow(row)
                        done[row_key(row, self.key_columns)] = row
                    fh.flush()
                    if time.monotonic() - synced >= SYNC_S:
                        os.fsync(fh.fileno())
                        synced = time.monotonic()
                    if progress is not None:
                        progress.update(len(result) if batch is not None else 1)
                    if received is not None:
                        received.check()  # a swallowed Ctrl-C stops the run here
            except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM through running.interruptible
                interrupted = exc
            except Exception:
                if received is None or received.signum is None:
                    raise
                # the interruption's aftermath (a SystemError from the numba call it hit)
                interrupted = running.Interrupted(received.signum)
            finally:
                results.close()  # leaving early stops the executor's work at once
                fh.flush()
                os.fsync(fh.fileno())
                if progress is not None:
                    progress.close()
        if interrupted is not None:
            saved = len(read_rows(self.partial, self.columns, self.key_columns, self.kind))
            print(f"interrupted: {saved} of {len(items)} {self.unit}s saved in "
                  f"{self.partial}; run the same command with --resume to finish",
                  file=sys.stderr)
            return None, running.interrupted_exit(interrupted)
        rows = [done[k] for k in keys]
        atomic_write(self.final, csv_text(self.columns, rows))
        self.partial.unlink()
        return rows, 0
