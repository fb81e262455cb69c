// Reads MCAP files with @mcap/core (the TypeScript reader Foxglove uses) and prints, per file,
// what its indexed reader and its stream reader decode, as one JSON object per line.
// Usage: node read_mcap.js FILE... (with @mcap/core and fzstd resolvable, NODE_PATH or beside it)
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");
const fzstd = require("fzstd");
const fs = require("fs");
const decompressHandlers = { zstd: (buf, size) => fzstd.decompress(buf, new Uint8Array(Number(size))) };
async function indexed(path) {
  const fd = await fs.promises.open(path, "r");
  const readable = {
    size: async () => BigInt((await fd.stat()).size),
    read: async (offset, length) => {
      const b = Buffer.alloc(Number(length));
      await fd.read(b, 0, Number(length), Number(offset));
      return new Uint8Array(b.buffer, b.byteOffset, b.length);
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
  const counts = {};
  for (const [id, ch] of reader.channelsById) {
    const s = reader.schemasById.get(ch.schemaId);
    counts[ch.topic] = { schema: s.name, encoding: s.encoding, n: 0 };
  }
  for await (const m of reader.readMessages()) {
    const ch = reader.channelsById.get(m.channelId);
    JSON.parse(new TextDecoder().decode(m.data));
    counts[ch.topic].n++;
  }
  await fd.close();
  return counts;
}
function stream(path) {
  const r = new McapStreamReader({ decompressHandlers });
  r.append(new Uint8Array(fs.readFileSync(path)));
  let n = 0, rec;
  for (; (rec = r.nextRecord()); ) if (rec.type === "Message") n++;
  return { messages: n, done: r.done() };
}
(async () => {
  for (const p of process.argv.slice(2)) {
    const out = { file: p };
    try { out.indexed = await indexed(p); } catch (e) { out.indexed_error = e.message; }
    try { out.stream = stream(p); } catch (e) { out.stream_error = e.message; }
    console.log(JSON.stringify(out));
  }
})();
