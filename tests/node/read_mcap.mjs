// Reads MCAP files as Foxglove does: @mcap/core's indexed reader (which needs a message index for
// every chunk), @mcap/support's decompressors, and the ROS 2 message parser and CDR reader of
// Foxglove (@foxglove/rosmsg, @foxglove/rosmsg2-serialization).  Prints one JSON object per file:
// per topic the message encoding, schema name, message count, first and last log time [ns, as a
// string], and per numeric leaf field (nested fields joined by ".") the count, the sum and the
// first values; an unreadable file prints {"file", "error"} and makes the exit status 1.
//
//   node read_mcap.mjs FILE...
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const FIRST = 5;
const text = new TextDecoder();

function leaves(value, prefix, out) {
  if (value === null || value === undefined) return;
  if (typeof value === "number" || typeof value === "boolean" || typeof value === "bigint") {
    out.push([prefix, Number(value)]);
  } else if (typeof value === "object" && !Array.isArray(value) && !ArrayBuffer.isView(value)) {
    for (const [k, v] of Object.entries(value)) leaves(v, prefix ? `${prefix}.${k}` : k, out);
  }
}

function decoderFor(channel, schema) {
  if (channel.messageEncoding === "json") return (data) => JSON.parse(text.decode(data));
  if (channel.messageEncoding === "cdr" && schema?.encoding === "ros2msg") {
    const reader = new MessageReader(parse(text.decode(schema.data), { ros2: true }));
    return (data) => {
      const msg = reader.readMessage(data);
      if (reader.lastReadHadTrailingBytes()) throw new Error(`${channel.topic}: CDR record longer than its schema`);
      return msg;
    };
  }
  throw new Error(`${channel.topic}: no decoder for ${channel.messageEncoding} / ${schema?.encoding}`);
}

const decompressHandlers = await loadDecompressHandlers();
let failed = false;
for (const file of process.argv.slice(2)) {
  let handle;
  try {
    handle = await open(file, "r");
    const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle), decompressHandlers });
    const topics = {};
    const decoders = new Map();
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      decoders.set(id, decoderFor(channel, schema));
      topics[channel.topic] ??= { encoding: channel.messageEncoding, schema: schema?.name ?? "", count: 0,
                                  first: null, last: null, fields: {} };
    }
    for await (const msg of reader.readMessages()) {
      const channel = reader.channelsById.get(msg.channelId);
      const t = topics[channel.topic];
      t.count += 1;
      t.first ??= msg.logTime.toString();
      t.last = msg.logTime.toString();
      const found = [];
      leaves(decoders.get(msg.channelId)(msg.data), "", found);
      for (const [path, v] of found) {
        const f = (t.fields[path] ??= { count: 0, sum: 0, first: [] });
        f.count += 1;
        if (Number.isFinite(v)) f.sum += v;
        if (f.first.length < FIRST) f.first.push(Number.isNaN(v) ? "NaN" : v);
      }
    }
    console.log(JSON.stringify({ file, topics }));
  } catch (err) {
    failed = true;
    console.log(JSON.stringify({ file, error: String(err?.message ?? err) }));
  } finally {
    await handle?.close();
  }
}
process.exit(failed ? 1 : 0);
