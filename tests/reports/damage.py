"""A seeded generator of damaged study folders, for the ``kneestudy report`` fuzz tests.

Each case copies a finished (synthetic, signed) study folder and applies one or two damages
drawn from :data:`DAMAGES` to one of its files: truncated, bytes flipped, replaced by random
bytes or emptied, deleted, a column dropped, a cell set to an odd value, rows duplicated or
dropped, text in another encoding, a manifest node of the wrong type or deleted, a manifest of
the wrong shape. Some cases then re-sign the open tables (as if the run itself had written the
odd data), which tests the analyses on valid-but-odd tables rather than the hash check. The
same seed gives the same cases.
"""

from __future__ import annotations

import hashlib
import io
import json
import random
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from kneestudy.infra import study_folder as contract

#: Values a damage puts in a table cell or a manifest node.
ODD_CELLS: tuple[str, ...] = (
    "", "nan", "inf", "-inf", "-1", "0", "1e400", "9" * 5000, "x", "true", "A", "Z", "S999",
    "\x00", "\ud800", "1.5", "-0", "[1]", "{}", "null", "é" * 300,
)  # fmt: skip
ODD_JSON: tuple[object, ...] = (
    None, [], {}, "", "x", 0, -1, 10**400, 1.5, True, [1, [2]], {"a": {"b": None}}, "\ud800",
    float("nan"), float("inf"),
)  # fmt: skip


@dataclass(frozen=True)
class Damage:
    """What one case did: the damages (name and file) and whether it re-signed the tables."""

    applied: tuple[tuple[str, str], ...]
    resigned: bool


def _files(folder: Path) -> list[Path]:
    return sorted(
        path
        for path in folder.rglob("*")
        if path.is_file() and "jobs" not in path.parts and "report" not in path.parts
    )


def _truncate(rng: random.Random, path: Path) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: rng.randrange(max(len(data), 1))])


def _flip_bytes(rng: random.Random, path: Path) -> None:
    data = bytearray(path.read_bytes())
    for _ in range(rng.choice([1, 3, 30])):
        if data:
            data[rng.randrange(len(data))] = rng.randrange(256)
    path.write_bytes(bytes(data))


def _garbage(rng: random.Random, path: Path) -> None:
    path.write_bytes(rng.randbytes(rng.choice([1, 64, 4096])))


def _empty(rng: random.Random, path: Path) -> None:
    path.write_bytes(b"")


def _delete(rng: random.Random, path: Path) -> None:
    path.unlink()


def _read(path: Path) -> pd.DataFrame:
    if path.suffix == ".parquet":
        return pd.read_parquet(path)
    return pd.read_csv(path, dtype=str, keep_default_na=False, comment="#")


def _write(table: pd.DataFrame, path: Path) -> None:
    if path.suffix == ".parquet":
        table.to_parquet(path, index=False)
        return
    header = [line for line in path.read_text(encoding="utf-8").splitlines() if line[:1] == "#"]
    buffer = io.StringIO()
    table.to_csv(buffer, index=False)
    text = "".join(line + "\n" for line in header) + buffer.getvalue()
    path.write_bytes(text.encode("utf-8", errors="surrogatepass"))


def _tabular(path: Path) -> bool:
    return path.suffix in (".csv", ".parquet")


def _drop_column(rng: random.Random, path: Path) -> None:
    table = _read(path)
    _write(table.drop(columns=rng.choice(list(table.columns))), path)


def _odd_cell(rng: random.Random, path: Path) -> None:
    table = _read(path).astype(object)
    if table.empty:
        return
    for _ in range(rng.choice([1, 1, 5])):
        row, column = rng.randrange(len(table)), rng.choice(list(table.columns))
        table.iat[row, table.columns.get_loc(column)] = rng.choice(ODD_CELLS)
    if path.suffix == ".parquet":
        table = table.astype(str)
    _write(table, path)


def _duplicate_rows(rng: random.Random, path: Path) -> None:
    table = _read(path)
    picked = table.sample(n=min(len(table), rng.choice([1, 5])), random_state=rng.randrange(2**32))
    _write(pd.concat([table, picked], ignore_index=True), path)


def _drop_rows(rng: random.Random, path: Path) -> None:
    table = _read(path)
    keep = table.sample(frac=rng.choice([0.0, 0.5, 0.9]), random_state=rng.randrange(2**32))
    _write(keep.sort_index(), path)


def _latin1(rng: random.Random, path: Path) -> None:
    text = path.read_bytes().decode("utf-8", errors="replace")
    path.write_bytes(text.replace("S0", "Sé").encode("latin-1", errors="replace"))


def _nodes(node: object, prefix: tuple = ()) -> list[tuple]:
    found = [prefix]
    if isinstance(node, dict):
        for key, value in node.items():
            found += _nodes(value, (*prefix, key))
    elif isinstance(node, list):
        for index, value in enumerate(node):
            found += _nodes(value, (*prefix, index))
    return found


def _json_text(document: object) -> bytes:
    # NaN and infinities as Python's json writes them (not strict JSON: a damage, too).
    return json.dumps(document, indent=2).encode("utf-8", errors="surrogatepass")


def _manifest_node(rng: random.Random, path: Path) -> None:
    document = json.loads(path.read_text(encoding="utf-8"))
    node_path = rng.choice(_nodes(document)[1:])
    parent = document
    for step in node_path[:-1]:
        parent = parent[step]
    if rng.random() < 0.3:
        del parent[node_path[-1]]
    else:
        parent[node_path[-1]] = rng.choice(ODD_JSON)
    path.write_bytes(_json_text(document))


def _manifest_top(rng: random.Random, path: Path) -> None:
    path.write_bytes(_json_text(rng.choice([[], "manifest", 42, None, [{"study": {}}]])))


#: The damages, by name: each takes the random source and a file, and the kind of file it fits.
DAMAGES: dict[str, tuple[Callable[[random.Random, Path], None], Callable[[Path], bool]]] = {
    "truncate": (_truncate, lambda p: True),
    "flip_bytes": (_flip_bytes, lambda p: True),
    "garbage": (_garbage, lambda p: True),
    "empty": (_empty, lambda p: True),
    "delete": (_delete, lambda p: True),
    "drop_column": (_drop_column, _tabular),
    "odd_cell": (_odd_cell, _tabular),
    "duplicate_rows": (_duplicate_rows, _tabular),
    "drop_rows": (_drop_rows, _tabular),
    "latin1": (_latin1, lambda p: p.suffix in (".csv", ".json")),
    "manifest_node": (_manifest_node, lambda p: p.name == contract.MANIFEST),
    "manifest_top": (_manifest_top, lambda p: p.name == contract.MANIFEST),
}


def resign(folder: Path) -> None:
    """Record the open tables' current SHA-256 in the manifest, as a finished run does."""
    path = folder / contract.MANIFEST
    manifest = json.loads(path.read_text(encoding="utf-8"))
    manifest["open_sha256"] = {
        name: hashlib.sha256((folder / name).read_bytes()).hexdigest()
        for name in contract.OPEN_TABLES
        if (folder / name).is_file()
    }
    path.write_text(json.dumps(manifest, indent=2) + "\n", encoding="utf-8")


def damage(folder: Path, rng: random.Random) -> Damage:
    """Apply one or two damages to files of ``folder`` (in place); maybe re-sign it."""
    applied: list[tuple[str, str]] = []
    resigned = False
    for _ in range(rng.choice([1, 1, 2])):
        files = _files(folder)
        if not files:
            break
        path = rng.choice(files)
        fitting = [name for name, (_, fits) in DAMAGES.items() if fits(path)]
        name = rng.choice(fitting)
        try:
            DAMAGES[name][0](rng, path)
        except (ValueError, KeyError, IndexError, TypeError, OSError, UnicodeError):
            continue  # a file an earlier damage made unreadable for this one
        applied.append((name, str(path.relative_to(folder))))
    manifest_intact = all(file != contract.MANIFEST for _, file in applied)
    if manifest_intact and rng.random() < 0.35:
        resign(folder)
        resigned = True
    return Damage(tuple(applied), resigned)
