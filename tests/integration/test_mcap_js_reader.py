"""The MCAP flight log through @mcap/core, the TypeScript reader Foxglove itself uses (from the
npm registry, with fzstd for the zstd chunks; exact versions and integrity hashes from
tests/integration/js/mcap-reader/package-lock.json): its indexed reader opens the file, lists
every channel with its schema and yields every message; its stream reader reads the same count.
Skipped where Node.js or npm is missing or the packages cannot be installed."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tests.integration.ws_client import MCAP_READER, installed
from tests.unit.logs.helpers import fly_into

pytestmark = pytest.mark.timeout(180)

@pytest.fixture(scope="module")
def reader() -> Path:
    """The folder with read_mcap.js and its pinned node_modules."""
    return installed(MCAP_READER, "read_mcap.js")


def test_mcap_core_reads_every_channel_and_message(tmp_path: Path, reader: Path) -> None:
    path = tmp_path / "f.mcap"
    fly_into([path])
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    expected = {ch.topic: (summary.schemas[ch.schema_id].name,
                           summary.statistics.channel_message_counts.get(cid, 0))
                for cid, ch in summary.channels.items()}
    done = subprocess.run([shutil.which("node") or "node", str(reader / "read_mcap.js"),
                           str(path)], cwd=reader, capture_output=True, text=True, timeout=60,
                          check=True)
    out = json.loads(done.stdout)
    assert "indexed_error" not in out, out.get("indexed_error")
    got = {t: (c["schema"], c["n"]) for t, c in out["indexed"].items()}
    assert got == expected
    assert all(c["encoding"] == "jsonschema" for c in out["indexed"].values())
    assert out["stream"] == {"messages": summary.statistics.message_count, "done": True}
