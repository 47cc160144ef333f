"""The campaign results table: a Parquet dataset, one partition per campaign.

Layout of a results folder::

    results/
      _hevval-results.json              # format, schema version, hevval version that made it
      campaign=20261220T101500-3f2a/    # one folder per campaign (hive partitioning)
        part-00000.parquet              # rows of the runs finished by then, written atomically
        part-00001.parquet

A new campaign only adds its own partition, so earlier files are never rewritten, and a
campaign stopped midway keeps every part it wrote.  Reading it back::

    import pandas as pd
    df = pd.read_parquet("results/")          # the partition column `campaign` comes along
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import secrets
from pathlib import Path

from hevval.core.errors import HevvalInputError

MANIFEST = "_hevval-results.json"  # "_" first: Parquet readers skip it
FORMAT = "hevval-campaign-results"
SCHEMA_VERSION = 1  # bump when a column changes meaning or type; adding a column keeps it


def new_campaign_id() -> str:
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S")
    return f"{now}-{secrets.token_hex(2)}"


def _manifest(folder: Path) -> dict | None:
    p = folder / MANIFEST
    if not p.exists():
        return None
    try:
        doc = json.loads(p.read_text())
        if doc.get("format") != FORMAT:
            raise ValueError
        return doc
    except (ValueError, OSError, AttributeError):
        raise HevvalInputError(p, "not a hevval results manifest") from None


def open_for_writing(folder: str | os.PathLike, kind: str, force: bool = False) -> Path:
    """Check (or create) the results folder ``folder`` for a campaign of ``kind``
    ("validate" or "simulate") and return it.

    A folder written by another hevval version is refused unless ``force`` (then this
    version's rows are added beside the old ones: the schema is the same); a folder of
    another schema version or kind is refused even then, because its rows would not
    concatenate.  Only the named folder is ever created, never its parents.
    """
    from hevval import __version__
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise HevvalInputError(folder, "results folder is an existing file")
    if not folder.parent.is_dir():
        raise HevvalInputError(folder, f"the folder {str(folder.parent)!r} does not exist")
    doc = _manifest(folder) if folder.is_dir() else None
    if folder.is_dir() and doc is None and any(folder.iterdir()):
        raise HevvalInputError(folder, "exists and is not a hevval results folder")
    if doc is not None:
        if doc.get("schema_version") != SCHEMA_VERSION or doc.get("kind") != kind:
            raise HevvalInputError(folder, f"holds {doc.get('kind')} results of schema version "
                                           f"{doc.get('schema_version')}; this hevval writes {kind} results of "
                                           f"schema version {SCHEMA_VERSION}: use another folder")
        if doc.get("hevval_version") != __version__ and not force:
            raise HevvalInputError(folder, f"written by hevval {doc.get('hevval_version')}, this is {__version__}: "
                                           "use another folder, or --force to add this version's rows beside them")
        return folder
    folder.mkdir(exist_ok=True)
    from hevval.core.atomic import write_text

    write_text(folder / MANIFEST, json.dumps({"format": FORMAT, "kind": kind, "schema_version": SCHEMA_VERSION,
                                              "hevval_version": __version__}, indent=1) + "\n")
    return folder


def _table(rows: list[dict], columns: dict[str, str]):
    import pyarrow as pa

    types = {"string": pa.string(), "float64": pa.float64(), "bool": pa.bool_(), "int64": pa.int64()}
    fields = [pa.field(k, types[t]) for k, t in columns.items()]
    cols = {k: [r.get(k) for r in rows] for k in columns}
    return pa.Table.from_pydict(cols, schema=pa.schema(fields))


class PartWriter:
    """Writes a campaign's rows as numbered Parquet parts in its partition, each atomically."""

    def __init__(self, folder: Path, campaign_id: str, columns: dict[str, str]):
        self.dir = Path(folder) / f"campaign={campaign_id}"
        self.columns = columns
        self.n = 0
        self._pending: list[dict] = []

    def add(self, rows: list[dict]) -> None:
        self._pending += rows

    def flush(self) -> None:
        if not self._pending:
            return
        import pyarrow.parquet as pq

        from hevval.core.atomic import atomic_path

        self.dir.mkdir(exist_ok=True)
        with atomic_path(self.dir / f"part-{self.n:05d}.parquet") as tmp:
            pq.write_table(_table(self._pending, self.columns), tmp, compression="zstd")
        self.n += 1
        self._pending = []


def read_results(folder: str | os.PathLike, kind: str | None = None):
    """The whole results table of ``folder`` as a pandas DataFrame (column ``campaign`` added).

    Any folder of this schema version is read, whichever hevval version wrote it."""
    import pyarrow.dataset as ds

    folder = Path(folder)
    if not folder.is_dir():
        raise HevvalInputError(folder, "results folder not found")
    doc = _manifest(folder)
    if doc is None:
        raise HevvalInputError(folder, f"not a hevval results folder (no {MANIFEST})")
    if doc.get("schema_version") != SCHEMA_VERSION:
        raise HevvalInputError(folder, f"results of schema version {doc.get('schema_version')}; "
                                       f"this hevval reads version {SCHEMA_VERSION}")
    if kind is not None and doc.get("kind") != kind:
        raise HevvalInputError(folder, f"holds {doc.get('kind')} results, not {kind} results")
    parts = sorted(folder.glob("campaign=*/part-*.parquet"))
    if not parts:
        import pandas as pd

        return pd.DataFrame()
    data = ds.dataset([str(p) for p in parts], format="parquet", partitioning="hive",
                      partition_base_dir=str(folder))
    return data.to_table().to_pandas()


def done(folder: Path) -> dict[tuple[str, str, str], bool]:
    """Every run already validated in ``folder`` (read, not an error row), keyed by (run, SHA-256 of
    its content, settings fingerprint), with its stored verdict (``run_passed``) of the latest
    campaign that validated it with that content and those settings.

    Keyed by the content hash: a log re-recorded in place has another hash and is validated again."""
    if not (folder / MANIFEST).exists():
        return {}
    df = read_results(folder)
    if df.empty:
        return {}
    ok = df[df["status"] != "error"].sort_values("campaign", kind="stable")
    out: dict = {}
    for key, passed in zip(zip(ok["run"], ok["sha256"], ok["settings"]), ok["run_passed"]):
        out[key] = bool(passed)  # the latest campaign's rows come last
    return out


def done_keys(folder: Path) -> set[tuple[str, str, str]]:
    """(run, sha256, settings) of every run already in ``folder`` that was read (not an error row)."""
    return set(done(folder))
