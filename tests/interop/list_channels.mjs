// Print what another MCAP implementation (@mcap/core, TypeScript) sees in a file, as JSON:
// every channel's topic, message encoding, schema name, schema encoding and schema size, the
// number of messages read per topic (decompressing every chunk through the index), the
// statistics' per-topic counts, the metadata and attachment names, and the first message of
// each channel decoded with protobufjs from the schema embedded in the file (as Foxglove does).
// Usage: node list_channels.mjs FILE.mcap
import { open } from "node:fs/promises";
import { McapIndexedReader } from "@mcap/core";
import { decompress as zstdDecompress } from "fzstd";
import lz4 from "lz4js";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";

const decompressHandlers = {
  zstd: (data, size) => zstdDecompress(data, new Uint8Array(Number(size))),
  lz4: (data) => Uint8Array.from(lz4.decompress(data)),
};

const path = process.argv[2];
const handle = await open(path, "r");
const readable = {
  size: async () => BigInt((await handle.stat()).size),
  read: async (offset, length) => {
    const buffer = new Uint8Array(Number(length));
    const { bytesRead } = await handle.read(buffer, 0, Number(length), Number(offset));
    if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
    return buffer;
  },
};
const reader = await McapIndexedReader.Initialize({ readable, decompressHandlers });
const channels = [...reader.channelsById.values()].map((channel) => {
  const schema = reader.schemasById.get(channel.schemaId);
  return {
    topic: channel.topic,
    messageEncoding: channel.messageEncoding,
    schemaName: schema?.name ?? null,
    schemaEncoding: schema?.encoding ?? null,
    schemaBytes: schema?.data.byteLength ?? 0,
  };
});
function decoderFor(schema) {
  const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
  const type = root.lookupType(schema.name);
  return (data) => type.toObject(type.decode(data), { longs: Number, defaults: true });
}

const counts = {};
const firstDecoded = {};
for await (const message of reader.readMessages()) {
  const channel = reader.channelsById.get(message.channelId);
  counts[channel.topic] = (counts[channel.topic] ?? 0) + 1;
  if (!(channel.topic in firstDecoded) && !channel.topic.endsWith("/image")) {
    firstDecoded[channel.topic] = decoderFor(reader.schemasById.get(channel.schemaId))(message.data);
  }
}
const statisticsCounts = {};
for (const [id, count] of reader.statistics?.channelMessageCounts ?? []) {
  statisticsCounts[reader.channelsById.get(id).topic] = Number(count);
}
const metadata = [...reader.metadataIndexes].map((index) => index.name);
const attachments = [...reader.attachmentIndexes].map((index) => index.name);
await handle.close();
console.log(JSON.stringify({ channels, counts, statisticsCounts, metadata, attachments, firstDecoded }));
