"""The results file of a campaign: JSON lines, one per finished scenario, resumable.

``DIR/results.jsonl`` starts with a header line (the normalized spec and its
digest); every finished scenario appends one line and is flushed to disk at
once, so an interrupted campaign loses at most the scenarios that were
running. Opening the store again resumes: the scenarios already in the file
are skipped, a half-written last line is dropped, and a spec that differs
from the header's is refused.
"""
from __future__ import annotations

import json
import os
from pathlib import Path

from ...core.validation import ParameterError
from .spec import CampaignSpec

RESULTS_FILE = "results.jsonl"
HEADER_KIND = "campaign"
RECORD_KIND = "scenario"


class ResultStore:
    """Append-only JSON-lines results of the campaign ``spec`` in ``directory``.

    Parameters
    ----------
    directory : path
        Created if needed.
    spec : CampaignSpec
        The campaign; must match the header of an existing file.

    Attributes
    ----------
    records : dict of int -> dict
        Finished scenarios by index (those found in the file, then appended ones).
    """

    def __init__(self, directory, spec: CampaignSpec):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path = self.directory / RESULTS_FILE
        self.spec = spec
        self.records: dict[int, dict] = {}
        if self.path.exists() and self.path.stat().st_size:
            header, records = read_results(self.path, repair=True)
            if header.get("digest") != spec.digest:
                raise ParameterError(
                    f"{self.path} holds a campaign with a different spec (digest "
                    f"{str(header.get('digest'))[:12]}, this spec {spec.digest[:12]}): "
                    "use another --output directory, or the spec that made it")
            self.records = {r["index"]: r for r in records}
        else:
            self._write_line({"kind": HEADER_KIND, "digest": spec.digest,
                              "spec": spec.normalized})

    def pending(self, scenarios) -> list:
        """The scenarios not in the file yet, in order."""
        return [s for s in scenarios if s.index not in self.records]

    def append(self, record: dict) -> None:
        """Write one finished scenario (flushed and synced before returning)."""
        self._write_line({"kind": RECORD_KIND, **record})
        self.records[record["index"]] = record

    def _write_line(self, item: dict) -> None:
        line = json.dumps(item, allow_nan=False, default=_json_default)
        with open(self.path, "a") as file:
            file.write(line + "\n")
            file.flush()
            os.fsync(file.fileno())


def read_results(path, *, repair: bool = False) -> tuple[dict, list[dict]]:
    """The header and the scenario records of a results file, sorted by index.

    A last line without its newline (the campaign was killed while writing
    it) is ignored, and with ``repair`` cut from the file so appending can
    go on. Any other malformed line is an error naming the line.
    """
    path = Path(path)
    text = path.read_text()
    if text and not text.endswith("\n"):
        complete = text[: text.rfind("\n") + 1]
        if repair:
            with open(path, "r+") as file:
                file.truncate(len(complete.encode()))
        text = complete
    lines = text.splitlines()
    if not lines:
        raise ParameterError(f"{path} has no header line")
    try:
        items = [json.loads(line) for line in lines]
    except ValueError as error:
        raise ParameterError(f"{path} is not a campaign results file: {error}") from None
    header = items[0]
    if header.get("kind") != HEADER_KIND:
        raise ParameterError(f"{path}: the first line is not a campaign header")
    records = {}
    for number, item in enumerate(items[1:], start=2):
        if item.get("kind") != RECORD_KIND or "index" not in item:
            raise ParameterError(f"{path}, line {number}: not a scenario record")
        item.pop("kind")
        records[item["index"]] = item  # a scenario written twice: the last one counts
    return header, [records[i] for i in sorted(records)]


def _json_default(value):
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    raise TypeError(f"{type(value).__name__} is not JSON serializable")
