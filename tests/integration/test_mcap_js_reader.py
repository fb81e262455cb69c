"""The MCAP flight log through @mcap/core, the TypeScript reader Foxglove itself uses (from the
npm registry, with fzstd for the zstd chunks): its indexed reader opens the file, lists every
channel with its schema and yields every message; its stream reader reads the same count.
Skipped where Node.js or npm is missing or the packages cannot be installed."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from tests.unit.logs.helpers import fly_into

pytestmark = pytest.mark.timeout(180)

SCRIPT = Path(__file__).parent / "js" / "read_mcap.js"


@pytest.fixture(scope="module")
def node_modules(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if shutil.which("node") is None or shutil.which("npm") is None:
        pytest.skip("Node.js or npm is not installed")
    d = tmp_path_factory.mktemp("mcapjs")
    done = subprocess.run(["npm", "install", "--no-audit", "--no-fund", "--prefix", str(d),
                           "@mcap/core@2", "fzstd@0.1"], capture_output=True, text=True,
                          timeout=150, check=False)
    if done.returncode != 0:
        pytest.skip(f"npm install failed: {done.stderr.strip().splitlines()[-1:]}")
    return d / "node_modules"


def test_mcap_core_reads_every_channel_and_message(tmp_path: Path, node_modules: Path) -> None:
    path = tmp_path / "f.mcap"
    fly_into([path])
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    expected = {ch.topic: (summary.schemas[ch.schema_id].name,
                           summary.statistics.channel_message_counts.get(cid, 0))
                for cid, ch in summary.channels.items()}
    done = subprocess.run([shutil.which("node") or "node", str(SCRIPT), str(path)],
                          capture_output=True, text=True, timeout=60, check=True,
                          env={**os.environ, "NODE_PATH": str(node_modules)})
    out = json.loads(done.stdout)
    assert "indexed_error" not in out, out.get("indexed_error")
    got = {t: (c["schema"], c["n"]) for t, c in out["indexed"].items()}
    assert got == expected
    assert all(c["encoding"] == "jsonschema" for c in out["indexed"].values())
    assert out["stream"] == {"messages": summary.statistics.message_count, "done": True}
