"""Reading ``.rrd`` files back with the ``rerun`` CLI shipped in the rerun-sdk wheel."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

#: One chunk in ``rerun rrd print``: "Chunk(...) with N rows (...) - /entity - data columns: [..]".
CHUNK_LINE = re.compile(r"with (\d+) rows .*? - (/\S*) - data columns: \[(.*)\]")


def rerun_cli() -> str:
    """The ``rerun`` executable beside this interpreter (the wheel's), else on PATH."""
    beside = Path(sys.executable).with_name("rerun")
    found = str(beside) if beside.exists() else shutil.which("rerun")
    if found is None:
        pytest.fail("the rerun CLI (from rerun-sdk) is not installed")
    return found


def verify_rrd(path: Path) -> None:
    """``rerun rrd verify`` (footers included) must pass."""
    result = subprocess.run([rerun_cli(), "rrd", "verify", str(path)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


def rrd_rows(path: Path) -> Counter:
    """Rows per ``(entity path, archetype)`` (``rerun rrd print``), e.g.
    ``rows["/signals/force", "Scalars"]``; blueprint entities included."""
    result = subprocess.run([rerun_cli(), "rrd", "print", str(path)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    rows: Counter = Counter()
    for match in CHUNK_LINE.finditer(result.stdout):
        archetypes = {column.split(":")[0] for column in match.group(3).split()}
        for archetype in archetypes:
            rows[match.group(2), archetype] += int(match.group(1))
    return rows


def rrd_chunks(path: Path) -> int:
    """Chunks in the file (``rerun rrd stats``: what a viewer streams one by one)."""
    result = subprocess.run([rerun_cli(), "rrd", "stats", str(path)], capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    match = re.search(r"num_chunks = ([\d ]+)\n", result.stdout)
    assert match, result.stdout
    return int(match.group(1).replace(" ", ""))


def logged(path, entity: str, column: str) -> list:
    """Every row of ``column`` (e.g. ``Points2D:positions``) logged at ``entity``, in order."""
    rows = []
    for chunk in RrdReader(str(path)).stream():
        if chunk.entity_path == f"/{entity}":
            batch = chunk.to_record_batch()
            if column in batch.schema.names:
                rows += batch.column(column).to_pylist()
    return rows
