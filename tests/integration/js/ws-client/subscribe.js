// A Foxglove WebSocket client nobody here wrote (@foxglove/ws-protocol's FoxgloveClient over
// the `ws` package): connects to URL, subscribes to every channel the server advertises and
// counts, per topic, the messages received and those whose payload parses as JSON.
// Usage: node subscribe.js ws://127.0.0.1:PORT SECONDS [MIN_PER_CHANNEL]
// Prints one JSON object on stdout: {"server": {...}, "channels": {topic: {...}}, "why": ...}
// and exits once every advertised channel has MIN_PER_CHANNEL messages, or after SECONDS.
"use strict";
const { FoxgloveClient } = require("@foxglove/ws-protocol");
const WebSocket = require("ws");

const [url, seconds = "10", minArg = "0"] = process.argv.slice(2);
const minPer = Number(minArg);
const channels = {}; // topic -> {schema, encoding, schemaEncoding, n, json}
const bySub = new Map(); // subscription id -> topic
const out = { server: null, subprotocol: null, channels, why: "timeout", errors: [] };
let finished = false;

function finish(why) {
  if (finished) return;
  finished = true;
  out.why = why;
  process.stdout.write(JSON.stringify(out) + "\n");
  try { client.close(); } catch (e) { /* already closed */ }
  process.exit(0);
}

// Both names of the protocol, as Foxglove's app offers them: the Foxglove SDK's servers speak
// it as "foxglove.sdk.v1" (the same messages), older servers as "foxglove.websocket.v1".
const ws = new WebSocket(url, ["foxglove.sdk.v1", FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
const client = new FoxgloveClient({ ws });
client.on("open", () => { out.subprotocol = ws.protocol; });
const decoder = new TextDecoder();
client.on("serverInfo", (info) => { out.server = { name: info.name, capabilities: info.capabilities }; });
client.on("advertise", (list) => {
  for (const ch of list) {
    channels[ch.topic] = { schema: ch.schemaName, encoding: ch.encoding,
                           schemaEncoding: ch.schemaEncoding, n: 0, json: 0 };
    bySub.set(client.subscribe(ch.id), ch.topic);
  }
});
client.on("message", ({ subscriptionId, data }) => {
  const c = channels[bySub.get(subscriptionId)];
  if (c === undefined) return;
  c.n += 1;
  try { JSON.parse(decoder.decode(data)); c.json += 1; } catch (e) { /* counted as not JSON */ }
  const all = Object.values(channels);
  if (minPer > 0 && all.length > 0 && all.every((x) => x.n >= minPer)) finish("enough");
});
client.on("error", (err) => { out.errors.push(String(err && err.message ? err.message : err)); });
client.on("close", () => finish("closed"));
setTimeout(() => finish("timeout"), Number(seconds) * 1000);
process.on("SIGTERM", () => finish("terminated"));
