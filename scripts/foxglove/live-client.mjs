// A real Foxglove WebSocket client for `host-sim run --live` (stage 27): npm
// @foxglove/ws-protocol's FoxgloveClient over the `ws` package, offering the subprotocol the
// Foxglove SDK server accepts (`foxglove.sdk.v1`; the library's own `foxglove.websocket.v1` is
// refused by the SDK).
//
//   node live-client.mjs URL OUT.json [--topic /sensor] [--min N] [--timeout-s S]
//                        [--set NAME=VALUE --bad NAME=VALUE --after N]
//
// Connects (retrying until the server is up), subscribes to --topic when it is advertised,
// decodes every JSON message and writes {messages: [...], times: n, advertised: [...],
// schemas: {...}, statuses: [...], parameters: [...]} to OUT.json once the server closes the
// connection (the run ended) or the timeout passes. With --set/--bad (Parameters capability):
// after N messages it reads every parameter, sets the --bad value (which must be refused),
// reads the parameter back, then sets the --set value and reads it back; every status and
// parameterValues message is recorded. Exit 0 when at least --min messages arrived.
import fs from "node:fs";
import wsProtocol from "@foxglove/ws-protocol";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;

const [url, outPath, ...rest] = process.argv.slice(2);
const opt = (name, dflt) => {
  const i = rest.indexOf(name);
  return i >= 0 ? rest[i + 1] : dflt;
};
const topic = opt("--topic", "/sensor");
const min = Number(opt("--min", "1"));
const timeoutS = Number(opt("--timeout-s", "60"));
const good = opt("--set", null);
const bad = opt("--bad", null);
const after = Number(opt("--after", "500"));
// --slow-ms N: block the event loop N ms per message (a deliberately slow client, benchmark).
const slowMs = Number(opt("--slow-ms", "0"));
const param = (nv) => {
  const [name, value] = nv.split("=");
  return { name, value: Number(value) };
};
if (!url || !outPath) {
  console.error("usage: node live-client.mjs URL OUT.json [--topic T] [--min N] [--timeout-s S]");
  process.exit(2);
}

const result = {
  messages: [], times: 0, advertised: [], schemas: {}, subscribed: false, statuses: [], parameters: [],
};
const decoder = new TextDecoder();
let done = false;
const started = Date.now();

function finish(why) {
  if (done) return;
  done = true;
  result.wall_s = (Date.now() - started) / 1000;
  fs.writeFileSync(outPath, JSON.stringify(result));
  console.log(`live-client: ${why}; ${result.messages.length} messages on ${topic}, ${result.times} time messages`);
  process.exit(result.messages.length >= min ? 0 : 1);
}

setTimeout(() => finish("timeout"), timeoutS * 1000);

function connect(attempt) {
  const ws = new WebSocket(url, ["foxglove.sdk.v1"]);
  ws.binaryType = "arraybuffer";
  let opened = false;
  ws.on("open", () => (opened = true));
  ws.on("error", () => {
    if (!opened && !done) setTimeout(() => connect(attempt + 1), 100);
  });
  const client = new FoxgloveClient({ ws });
  client.on("error", () => {});
  const subs = new Map();
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      result.advertised.push(ch.topic);
      result.schemas[ch.topic] = { encoding: ch.encoding, schemaName: ch.schemaName, schema: ch.schema };
      if (ch.topic === topic && !result.subscribed) {
        subs.set(client.subscribe(ch.id), ch);
        result.subscribed = true;
      }
    }
  });
  let tuned = false;
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    if (!subs.has(subscriptionId)) return;
    const m = JSON.parse(decoder.decode(data));
    m.__log_time_ns = timestamp.toString();
    result.messages.push(m);
    result.first_ms ??= Date.now();
    result.last_ms = Date.now();
    if (slowMs > 0) {
      const until = Date.now() + slowMs;
      while (Date.now() < until);
    }
    if ((good || bad) && !tuned && result.messages.length >= after) {
      tuned = true;
      const names = [good, bad].filter(Boolean).map((nv) => param(nv).name);
      client.getParameters([], "all");
      if (bad) {
        client.setParameters([param(bad)], "bad");
        client.getParameters(names, "after-bad");
      }
      if (good) {
        client.setParameters([param(good)], "good");
        client.getParameters(names, "after-good");
      }
    }
  });
  client.on("status", (s) => result.statuses.push({ level: s.level, message: s.message, at: result.messages.length }));
  client.on("parameterValues", (p) =>
    result.parameters.push({ id: p.id ?? null, parameters: p.parameters, at: result.messages.length }),
  );
  client.on("time", () => (result.times += 1));
  client.on("close", () => {
    if (opened) finish("connection closed");
  });
}

connect(0);
