// A second, independent reader of muscle_ros bags, in the parsing stack Foxglove uses:
// @mcap/core (indexed reader) + @mcap/support (zstd/lz4 chunk decompression) +
// @foxglove/rosmsg (parse(text, {ros2: true})) + @foxglove/rosmsg2-serialization (MessageReader),
// exactly as Foxglove's parseChannel does for a `cdr` channel with a `ros2msg` schema
// (foxglove/studio packages/mcap-support/src/parseChannel.ts).
//
// usage: node check_bag.mjs BAG_DIR_OR_MCAP
// Prints one JSON object on stdout; exit 0 if every schema parses, every message decodes
// without trailing bytes, the counts match the summary statistics and every JointState's
// position/velocity/effort arrays are empty or as long as its names; exit 1 otherwise,
// exit 2 for a bad argument.

import { open, readdir, stat } from "node:fs/promises";
import path from "node:path";

import { McapIndexedReader } from "@mcap/core";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

async function findMcap(p) {
  const st = await stat(p);
  if (st.isFile()) return p;
  const files = (await readdir(p)).filter((f) => f.endsWith(".mcap"));
  const preferred = `${path.basename(p)}_0.mcap`;
  if (files.includes(preferred)) return path.join(p, preferred);
  if (files.length !== 1) throw new Error(`${p}: expected one .mcap file, found ${files.length}`);
  return path.join(p, files[0]);
}

function fileReadable(handle, size) {
  return {
    size: async () => BigInt(size),
    read: async (offset, length) => {
      const buf = new Uint8Array(Number(length));
      let done = 0;
      while (done < buf.length) {
        const { bytesRead } = await handle.read(buf, done, buf.length - done, Number(offset) + done);
        if (bytesRead === 0) throw new Error(`short read at ${offset}`);
        done += bytesRead;
      }
      return buf;
    },
  };
}

// What Foxglove does with a cdr/ros2msg channel (parseChannel): parse, then build the reader.
function parseRos2Channel(channel, schema) {
  if (channel.messageEncoding !== "cdr") throw new Error(`message encoding ${channel.messageEncoding}, expected cdr`);
  if (schema == undefined) throw new Error("channel has no schema");
  if (schema.encoding !== "ros2msg") throw new Error(`schema encoding ${schema.encoding}, expected ros2msg`);
  if (schema.data.length === 0) throw new Error(`Schema for ${schema.name} is empty`);
  const text = new TextDecoder().decode(schema.data);
  const definitions = parse(text, { ros2: true });
  return new MessageReader(definitions);
}

function rosbag2Metadata(records) {
  const rec = records.find((m) => m.name === "rosbag2");
  if (rec == undefined) return { present: false };
  const text = rec.metadata.get("serialized_metadata") ?? "";
  const version = /^version: *(\d+) *$/m.exec(text);
  return {
    present: true,
    // rosbag2_storage_mcap decodes this text as a bare BagMetadata node (node["version"]).
    bare: version != undefined && !/^rosbag2_bagfile_information:/m.test(text),
    version: version ? Number(version[1]) : null,
    keys: [...rec.metadata.keys()].sort(),
  };
}

async function main() {
  const arg = process.argv[2];
  if (!arg) {
    process.stderr.write("usage: node check_bag.mjs BAG_DIR_OR_MCAP\n");
    return 2;
  }
  let file;
  try {
    file = await findMcap(arg);
  } catch (err) {
    process.stderr.write(`check_bag: ${err.message}\n`);
    return 2;
  }
  const handle = await open(file, "r");
  try {
    const { size } = await handle.stat();
    const reader = await McapIndexedReader.Initialize({
      readable: fileReadable(handle, size),
      decompressHandlers: await loadDecompressHandlers(),
    });
    const topics = {};
    const readers = new Map();
    const problems = [];
    for (const [id, channel] of reader.channelsById) {
      const schema = reader.schemasById.get(channel.schemaId);
      const summaryCount = Number(reader.statistics?.channelMessageCounts.get(id) ?? 0n);
      const t = {
        type: schema?.name ?? "",
        schema_ok: false,
        error: null,
        summary_count: summaryCount,
        decoded: 0,
        decode_errors: 0,
        trailing_bytes: 0,
      };
      try {
        readers.set(id, parseRos2Channel(channel, schema));
        t.schema_ok = true;
      } catch (err) {
        t.error = String(err.message ?? err);
        problems.push(`${channel.topic}: schema ${t.type}: ${t.error}`);
      }
      if (t.type === "sensor_msgs/msg/JointState") {
        t.joint_state = { names_min: null, names_max: null, array_length_mismatches: 0 };
      }
      topics[channel.topic] = t;
    }
    let total = 0;
    let zeroLogTimes = 0;
    for await (const msg of reader.readMessages()) {
      total += 1;
      if (msg.logTime === 0n) zeroLogTimes += 1;
      const channel = reader.channelsById.get(msg.channelId);
      const t = topics[channel.topic];
      const r = readers.get(msg.channelId);
      if (r == undefined) continue;
      let m;
      try {
        m = r.readMessage(msg.data);
      } catch (err) {
        t.decode_errors += 1;
        if (t.decode_errors === 1) problems.push(`${channel.topic}: cannot decode: ${err.message ?? err}`);
        continue;
      }
      t.decoded += 1;
      if (r.lastReadHadTrailingBytes()) t.trailing_bytes += 1;
      if (t.joint_state) {
        const n = m.name.length;
        const js = t.joint_state;
        js.names_min = js.names_min === null ? n : Math.min(js.names_min, n);
        js.names_max = js.names_max === null ? n : Math.max(js.names_max, n);
        for (const key of ["position", "velocity", "effort"]) {
          const len = m[key].length;
          if (len !== 0 && len !== n) js.array_length_mismatches += 1;
        }
      }
    }
    const metadataRecords = [];
    for await (const md of reader.readMetadata()) metadataRecords.push(md);
    for (const [topic, t] of Object.entries(topics)) {
      if (t.schema_ok && t.decoded !== t.summary_count) {
        problems.push(`${topic}: decoded ${t.decoded} messages, the summary says ${t.summary_count}`);
      }
      if (t.trailing_bytes) problems.push(`${topic}: ${t.trailing_bytes} messages with trailing bytes`);
      if (t.joint_state?.array_length_mismatches) {
        problems.push(`${topic}: ${t.joint_state.array_length_mismatches} JointState arrays not as long as name`);
      }
    }
    const summaryTotal = Number(reader.statistics?.messageCount ?? 0n);
    if (total !== summaryTotal) problems.push(`read ${total} messages, the summary says ${summaryTotal}`);
    if (zeroLogTimes) problems.push(`${zeroLogTimes} messages with log_time 0`);
    const out = {
      file,
      profile: reader.header.profile,
      library: reader.header.library,
      chunks: reader.chunkIndexes.length,
      messages: total,
      summary_messages: summaryTotal,
      decoded: Object.values(topics).reduce((s, t) => s + t.decoded, 0),
      schemas_parsed: Object.values(topics).filter((t) => t.schema_ok).length,
      channels: Object.keys(topics).length,
      rosbag2_metadata: rosbag2Metadata(metadataRecords),
      metadata_records: metadataRecords.map((m) => m.name),
      topics,
      problems,
      ok: problems.length === 0,
    };
    process.stdout.write(JSON.stringify(out, null, 1) + "\n");
    return out.ok ? 0 : 1;
  } finally {
    await handle.close();
  }
}

main().then(
  (code) => process.exit(code),
  (err) => {
    process.stderr.write(`check_bag: ${err.stack ?? err}\n`);
    process.exit(1);
  },
);
