"""``flv-ros estimate``: bending-frequency estimates from a CSV of INS rates.

    flv-ros estimate INPUT.csv --fs HZ [--vehicle FILE | --bands LO:HI,LO:HI,LO:HI]
                     --out OUT.csv [--plane pitch] [--margin 0.15] [--reference arx]

INPUT has a header row with columns ``t,q`` (and optionally ``delta``).  OUT has the
header ``t,omega_1..n,amp_1..n,lock_1..n``, one row per input sample.  Band limits are in
rad/s; with ``--bands`` the nominal value of a band is its geometric centre; with
``--vehicle`` (or neither: the packaged vehicle) the bands come from
:func:`flv_ros.core.estimator.bands_from_table`.  Non-numeric cells, a missing column or
an empty file are input errors (exit 2); isolated non-finite ``q`` samples are rejected
by the estimator (the row is written with the held estimates) and counted on stderr.
The output is written to a temporary file and renamed, so an error leaves no file.

``--reference arx`` uses the ``delta`` column (the actuator command, rad) as a
model reference: the per-band input-output fit of the estimator (module docstring of
:mod:`flv_ros.core.estimator`, step 7) gives the plant's own modal frequencies instead
of the closed-loop pole frequencies.  It is opt-in: on a closed-loop record whose
command carries no in-band excitation besides the feedback of the measured rate, the
fit is ill-conditioned and worse than the output-only estimate (docs/estimator.md).  A
``delta`` column without ``--reference`` is read and ignored; ``--reference`` without a
``delta`` column is an input error; with ``--reference`` a non-finite ``delta`` rejects
its row like a non-finite ``q``.
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import sys
import tempfile
from pathlib import Path

from flv_ros.core.errors import InputError
from flv_ros.core.estimator import Band, SubbandEstimator, bands_from_table


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Declare the command's arguments."""
    parser.add_argument("input", metavar="INPUT.csv", help="CSV with header t,q[,delta]")
    parser.add_argument("--fs", type=float, required=True, help="sample rate, Hz")
    src = parser.add_mutually_exclusive_group()
    src.add_argument("--vehicle", metavar="FILE", help="vehicle file (bands from its table)")
    src.add_argument("--bands", metavar="LO:HI,...", help="band limits, rad/s")
    parser.add_argument("--plane", default="pitch", choices=("pitch", "yaw"))
    parser.add_argument("--margin", type=float, default=0.15, help="band dispersion margin")
    parser.add_argument("--out", required=True, metavar="OUT.csv", help="output CSV")
    parser.add_argument("--reference", default="none", choices=("none", "arx"),
                        help="use the delta column as a model reference (input-output fit)")


def parse_bands(text: str) -> tuple[Band, ...]:
    """Parse ``LO:HI,LO:HI,...`` (rad/s); the nominal value is the geometric centre."""
    bands = []
    for i, item in enumerate(text.split(",")):
        parts = item.strip().split(":")
        if len(parts) != 2:
            raise InputError(f"expected LO:HI, got {item!r}", source="--bands", key=f"band {i + 1}")
        try:
            lo, hi = float(parts[0]), float(parts[1])
        except ValueError:
            raise InputError(
                f"band limits must be numbers, got {item!r}", source="--bands", key=f"band {i + 1}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
            raise InputError(
                f"need 0 < LO < HI, got {item!r}", source="--bands", key=f"band {i + 1}"
            )
        bands.append(Band(lo, hi, math.sqrt(lo * hi)))
    for i in range(1, len(bands)):
        if bands[i].lo < bands[i - 1].hi:
            raise InputError("bands overlap or are not increasing", source="--bands")
    return tuple(bands)


def read_rates(path: str) -> tuple[list[float], list[float], list[float] | None]:
    """Read ``t,q[,delta]`` from a CSV with a header row.

    Non-finite values (``nan``, ``inf``) are kept for the estimator to reject; cells that
    are not numbers raise :class:`InputError` naming the row.
    """
    try:
        fh = open(path, newline="")  # noqa: SIM115 - closed below
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror})", source=path) from None
    with fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise InputError("empty file", source=path)
        names = [h.strip() for h in header]
        for col in ("t", "q"):
            if col not in names:
                raise InputError(f"missing column {col!r} (header: {','.join(names)})",
                                 source=path, key=col)
        it, iq = names.index("t"), names.index("q")
        idl = names.index("delta") if "delta" in names else None
        t, q, d = [], [], ([] if idl is not None else None)
        for lineno, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) < len(names):
                raise InputError(f"expected {len(names)} columns, got {len(row)}",
                                 source=path, key=f"row {lineno}")
            try:
                ti = float(row[it])
                qi = float(row[iq])
                di = float(row[idl]) if idl is not None else None
            except ValueError:
                raise InputError(f"non-numeric value in {row!r}", source=path,
                                 key=f"row {lineno}") from None
            if not math.isfinite(ti):
                raise InputError("non-finite time", source=path, key=f"row {lineno}")
            t.append(ti)
            q.append(qi)
            if d is not None:
                d.append(di)
        if not t:
            raise InputError("no data rows", source=path)
    return t, q, d


def _bands_from_args(args: argparse.Namespace) -> tuple[Band, ...]:
    if args.bands:
        return parse_bands(args.bands)
    from flv_ros.core.vehicle import load_vehicle

    vehicle = load_vehicle(args.vehicle)
    return bands_from_table(vehicle.times, vehicle.modal_omega(args.plane), margin=args.margin)


def run(args: argparse.Namespace) -> int:
    """Run the estimator over INPUT and write OUT; returns the exit status."""
    if not (math.isfinite(args.fs) and args.fs > 0):
        raise InputError(f"must be a positive number, got {args.fs}", source="--fs")
    bands = _bands_from_args(args)
    t, q, d = read_rates(args.input)
    reference = getattr(args, "reference", "none")
    if reference != "none" and d is None:
        raise InputError("--reference needs a 'delta' column", source=args.input, key="delta")
    est = SubbandEstimator(bands, args.fs, reference=None if reference == "none" else reference)
    n = len(bands)
    header = (["t"] + [f"omega_{j + 1}" for j in range(n)] + [f"amp_{j + 1}" for j in range(n)]
              + [f"lock_{j + 1}" for j in range(n)])
    out_path = Path(args.out)
    out_dir = out_path.parent if str(out_path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{out_path.name}.", suffix=".tmp", dir=out_dir)
    except OSError as exc:
        raise InputError(f"cannot write ({exc.strerror})", source=args.out) from None
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(header)
            out = None
            for i, qi in enumerate(q):
                out = est.update(qi, None if d is None else d[i])
                w.writerow(
                    [repr(t[i])]
                    + [repr(float(v)) for v in out.omega_hat]
                    + [repr(float(v)) for v in out.amplitude]
                    + [str(int(v)) for v in out.lock]
                )
        os.replace(tmp, out_path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    if est.rejected:
        print(f"flv-ros estimate: {est.rejected} non-finite sample(s) rejected", file=sys.stderr)
    return 0
