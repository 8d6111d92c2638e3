"""The results store of a campaign: one Parquet file per finished task, written atomically.

Layout under ``--out``::

    campaign.json                  the campaign's identity (CampaignSpec.identity)
    runs/task-FFFFFF-LLLLLL.parquet  runs F..L of one task (one row per run)
    failures/task-FFFFFF-LLLLLL.json a task that raised: its runs, seeds and error

A task file is written to a temporary name in the same directory and renamed
(``os.replace``, atomic on POSIX), so a killed client leaves whole tasks or none.  The
file name is the task's run range (the tasks are fixed by the campaign), so a task
written twice replaces itself: no run is counted twice.  Columns: ``run`` and
``noise_seed`` (int64) and one per result array of
:func:`flv_ros.core.montecarlo.result_keys`, a fixed-size list of the run's values
flattened in C order (their shapes in the schema metadata ``flv_shapes``); float64
values round-trip bit for bit.
"""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from flv_ros.core.errors import InputError
from flv_ros.core.montecarlo import concat_parts, result_keys

MANIFEST = "campaign.json"


def task_name(runs: Sequence[int]) -> str:
    return f"task-{runs[0]:06d}-{runs[-1]:06d}"


def _atomic_write(path: Path, write) -> None:
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        write(tmp)
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def to_table(part: dict, noise_seeds: Sequence[int]) -> pa.Table:
    """One task's results (``run_chunk`` output) as a table, one row per run."""
    runs = np.asarray(part["runs"], dtype=np.int64)
    cols = {"run": pa.array(runs), "noise_seed": pa.array(np.asarray(noise_seeds, np.int64))}
    shapes = {}
    for k in result_keys(part):
        a = np.ascontiguousarray(part[k])
        shapes[k] = [str(a.dtype), list(a.shape[1:])]
        width = int(np.prod(a.shape[1:], dtype=np.int64))
        cols[k] = pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1)), width)
    table = pa.table(cols)
    return table.replace_schema_metadata({"flv_shapes": json.dumps(shapes)})


def from_table(table: pa.Table) -> dict:
    """The inverse of :func:`to_table`."""
    shapes = json.loads(table.schema.metadata[b"flv_shapes"])
    n = table.num_rows
    out = {"runs": table.column("run").to_numpy().tolist(),
           "noise_seed": table.column("noise_seed").to_numpy()}
    for k, (dtype, shape) in shapes.items():
        flat = table.column(k).combine_chunks().flatten().to_numpy(zero_copy_only=False)
        out[k] = np.asarray(flat, dtype=dtype).reshape(n, *shape)
    return out


class Store:
    """The store under ``root`` (module docstring)."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.runs_dir = self.root / "runs"
        self.fail_dir = self.root / "failures"

    def exists(self) -> bool:
        return (self.root / MANIFEST).exists()

    def check(self, identity: dict, *, resume: bool) -> None:
        """Refuse to mix campaigns: an existing store needs ``resume`` and the same
        identity.  Writes nothing."""
        if self.root.exists() and not self.root.is_dir():
            raise InputError("exists and is not a directory", source=str(self.root))
        if not self.exists():
            return
        if not resume:
            raise InputError("holds a campaign store: pass --resume to continue it, or "
                             "choose another --out", source=str(self.root))
        try:
            old = json.loads((self.root / MANIFEST).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"unreadable ({exc.__class__.__name__})",
                             source=str(self.root / MANIFEST)) from None
        for k in sorted(set(old) | set(identity)):
            if old.get(k) != identity.get(k):
                sub = ""
                if isinstance(old.get(k), dict) and isinstance(identity.get(k), dict):
                    diff = [s for s in identity[k] if old[k].get(s) != identity[k][s]]
                    sub = f".{diff[0]}" if diff else ""
                raise InputError("the store holds another campaign (differs here); "
                                 "use a new --out", source=str(self.root / MANIFEST),
                                 key=f"{k}{sub}")

    def create(self, identity: dict) -> None:
        """Make the directories and the manifest (kept when resuming); remove the
        temporary files of writes a killed client did not finish."""
        try:
            self.runs_dir.mkdir(parents=True, exist_ok=True)
            self.fail_dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise InputError(f"cannot create the store ({exc.__class__.__name__})",
                             source=str(self.root)) from None
        for d in (self.runs_dir, self.fail_dir):  # a write cut by a killed client
            for tmp in d.glob(".task-*.tmp-*"):
                tmp.unlink()
        if not self.exists():
            _atomic_write(self.root / MANIFEST,
                          lambda p: p.write_text(json.dumps(identity, indent=1) + "\n"))

    def _path(self, runs: Sequence[int]) -> Path:
        return self.runs_dir / f"{task_name(runs)}.parquet"

    def has(self, runs: Sequence[int]) -> bool:
        return self._path(runs).exists()

    def write(self, part: dict, noise_seeds: Sequence[int]) -> None:
        """Store one finished task and clear an earlier failure of it."""
        table = to_table(part, noise_seeds)
        _atomic_write(self._path(part["runs"]), lambda p: pq.write_table(table, p))
        fail = self.fail_dir / f"{task_name(part['runs'])}.json"
        if fail.exists():
            fail.unlink()

    def write_failure(self, runs: Sequence[int], record: dict) -> None:
        path = self.fail_dir / f"{task_name(runs)}.json"
        _atomic_write(path, lambda p: p.write_text(json.dumps(record, indent=1) + "\n"))

    def failures(self) -> list[dict]:
        return [json.loads(p.read_text()) for p in sorted(self.fail_dir.glob("task-*.json"))]

    def stored_runs(self) -> int:
        return sum(pq.read_metadata(p).num_rows for p in self._files())

    def _files(self) -> list[Path]:
        return sorted(self.runs_dir.glob("task-*.parquet"))

    def read(self) -> dict | None:
        """Every stored run, in run order (None: the store is empty)."""
        parts = [from_table(pq.read_table(p)) for p in self._files()]
        if not parts:
            return None
        parts.sort(key=lambda p: p["runs"][0])
        seen: set[int] = set()
        for p in parts:
            dup = seen.intersection(p["runs"])
            if dup:
                raise InputError(f"run {min(dup)} stored twice", source=str(self.runs_dir))
            seen.update(p["runs"])
        out = concat_parts(parts)
        out["noise_seed"] = np.concatenate([p["noise_seed"] for p in parts])
        return out
