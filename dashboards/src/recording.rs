//! MCAP recordings of the runtime's messages (profile `tellegen`; the ROS 2 form is
//! [`crate::ros2_recording`], written through the same [`McapFile`]).
//!
//! Every message is stored as JSON (`message_encoding = "json"`) on a channel named by its key
//! expression, with its type's JSON schema (`tellegen.<Type>`, `schema_encoding =
//! "jsonschema"`): any MCAP tool can read a recording without the Rust types. A payload that
//! does not decode (another wire version, garbage) is kept as it came (`tellegen-wire`, no
//! schema), and counted: nothing is dropped. `log_time` is the receive time (ns since the Unix
//! epoch), `publish_time` the sender's header stamp (ns of its monotonic clock).
//!
//! Chunks are zstd-compressed and closed every `flush_every`, so a recorder killed at any moment
//! leaves a file that reads up to its last closed chunk. [`read`] says where the rest is
//! damaged (byte offset and why) instead of failing the whole file.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mcap::records::Record;
use serde_json::Value;

use crate::codec::{Kind, kind_named, kind_of};
use crate::error::{Error, Result};

/// The messages' encoding in a recording (MCAP's `message_encoding`).
pub const MESSAGE_ENCODING: &str = "json";
/// The schemas' encoding (MCAP's `schema.encoding`).
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// Payloads that did not decode, as received.
pub const RAW_ENCODING: &str = "tellegen-wire";

/// An MCAP file being written, whatever its profile: zstd chunks, each closed at the latest
/// `flush_every` after its first message (so that a recorder killed at any moment leaves a file
/// that reads up to its last closed chunk), a sequence number per channel.
pub struct McapFile {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    sequence: HashMap<u16, u32>,
    flush_every: Duration,
    last_flush: Instant,
}

impl std::fmt::Debug for McapFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "McapFile({})", self.path.display())
    }
}

impl McapFile {
    /// A new file at `path` with MCAP profile `profile` (`tellegen`, `ros2`).
    pub fn create(path: &Path, profile: &str, flush_every: Duration) -> Result<McapFile> {
        let file = File::create(path).map_err(|source| Error::Io {
            path: path.to_owned(),
            source,
        })?;
        let writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile(profile)
            .create(BufWriter::new(file))
            .map_err(|source| Error::Write {
                path: path.to_owned(),
                source,
            })?;
        Ok(McapFile {
            path: path.to_owned(),
            writer,
            sequence: HashMap::new(),
            flush_every,
            last_flush: Instant::now(),
        })
    }

    fn mcap<T>(&self, r: mcap::McapResult<T>) -> Result<T> {
        r.map_err(|source| Error::Write {
            path: self.path.clone(),
            source,
        })
    }

    /// A schema named `name` in `encoding` (`jsonschema`, `ros2msg`): its id.
    pub fn schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> Result<u16> {
        let r = self.writer.add_schema(name, encoding, data);
        self.mcap(r)
    }

    /// A channel of `topic` with `schema` (0: none) and `message_encoding`: its id.
    pub fn channel(
        &mut self,
        schema: u16,
        topic: &str,
        message_encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> Result<u16> {
        let r = self
            .writer
            .add_channel(schema, topic, message_encoding, metadata);
        self.mcap(r)
    }

    /// A metadata record `name`.
    pub fn metadata(&mut self, name: &str, metadata: BTreeMap<String, String>) -> Result<()> {
        let r = self.writer.write_metadata(&mcap::records::Metadata {
            name: name.to_owned(),
            metadata,
        });
        self.mcap(r)
    }

    /// One message on `channel`, received at `log_time_ns` and stamped `publish_time_ns` (ns).
    pub fn message(
        &mut self,
        channel: u16,
        log_time_ns: u64,
        publish_time_ns: u64,
        data: &[u8],
    ) -> Result<()> {
        let seq = self.sequence.entry(channel).or_default();
        *seq = seq.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        let r = self.writer.write_to_known_channel(&header, data);
        self.mcap(r)?;
        if self.last_flush.elapsed() >= self.flush_every {
            self.flush()?;
        }
        Ok(())
    }

    /// Closes the current chunk and writes it out: everything so far survives a crash.
    pub fn flush(&mut self) -> Result<()> {
        self.last_flush = Instant::now();
        let r = self.writer.flush();
        self.mcap(r)
    }

    /// Writes the summary and the footer.
    pub fn finish(mut self) -> Result<()> {
        let r = self.writer.finish().map(|_| ());
        self.mcap(r)
    }
}

/// Writes a recording of the runtime's own messages (profile `tellegen`, JSON).
pub struct RecordWriter {
    file: McapFile,
    channels: HashMap<(String, bool), u16>,
    schemas: HashMap<u8, u16>,
    /// Messages written, and of those kept raw.
    pub written: u64,
    /// (see `written`).
    pub raw: u64,
}

impl std::fmt::Debug for RecordWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "RecordWriter({:?}, {} written)", self.file, self.written)
    }
}

impl RecordWriter {
    /// A new recording at `path`, its messages in the file within `flush_every` of their
    /// arrival.
    pub fn create(path: &Path, flush_every: Duration) -> Result<Self> {
        Ok(RecordWriter {
            file: McapFile::create(path, "tellegen", flush_every)?,
            channels: HashMap::new(),
            schemas: HashMap::new(),
            written: 0,
            raw: 0,
        })
    }

    fn channel(&mut self, topic: &str, kind: Option<&Kind>) -> Result<u16> {
        let key = (topic.to_owned(), kind.is_none());
        if let Some(&id) = self.channels.get(&key) {
            return Ok(id);
        }
        let (schema, encoding) = match kind {
            Some(k) => {
                let schema = match self.schemas.get(&k.kind) {
                    Some(&s) => s,
                    None => {
                        let data = serde_json::to_vec(&k.schema()).expect("a schema is JSON");
                        let s = self.file.schema(&k.schema_name(), SCHEMA_ENCODING, &data)?;
                        self.schemas.insert(k.kind, s);
                        s
                    }
                };
                (schema, MESSAGE_ENCODING)
            }
            None => (0, RAW_ENCODING),
        };
        let id = self
            .file
            .channel(schema, topic, encoding, &BTreeMap::new())?;
        self.channels.insert(key, id);
        Ok(id)
    }

    /// One received payload on `topic` at `log_time_ns`.
    pub fn write(&mut self, topic: &str, log_time_ns: u64, payload: &[u8]) -> Result<()> {
        let decoded = kind_of(payload).and_then(|k| k.to_json(payload).map(|v| (k, v)));
        let (channel, data, publish_time) = match decoded {
            Ok((kind, json)) => {
                let stamp = json["header"]["stamp_ns"].as_u64().unwrap_or(log_time_ns);
                let id = self.channel(topic, Some(kind))?;
                (id, serde_json::to_vec(&json).expect("JSON"), stamp)
            }
            Err(e) => {
                tracing::warn!(
                    topic,
                    "kept a payload that does not decode ({e}) as raw bytes"
                );
                self.raw += 1;
                (self.channel(topic, None)?, payload.to_vec(), log_time_ns)
            }
        };
        self.file
            .message(channel, log_time_ns, publish_time, &data)?;
        self.written += 1;
        Ok(())
    }

    /// Closes the current chunk and writes it out: everything so far survives a crash.
    pub fn flush(&mut self) -> Result<()> {
        self.file.flush()
    }

    /// Writes the summary and the footer.
    pub fn finish(self) -> Result<()> {
        self.file.finish()
    }
}

/// One recorded message.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// Its key.
    pub topic: String,
    /// Receive time, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// The header's stamp (the sender's monotonic clock) \[ns\]; the receive time for raw payloads.
    pub publish_time_ns: u64,
    /// `tellegen.<Type>`, empty for raw payloads.
    pub schema: String,
    /// [`MESSAGE_ENCODING`] or [`RAW_ENCODING`].
    pub encoding: String,
    /// The message's bytes in that encoding.
    pub data: Vec<u8>,
}

impl Recorded {
    /// The message as JSON (`None` for raw payloads or JSON that does not parse).
    pub fn json(&self) -> Option<Value> {
        (self.encoding == MESSAGE_ENCODING)
            .then(|| serde_json::from_slice(&self.data).ok())
            .flatten()
    }

    /// The message as a wire payload again.
    pub fn payload(&self) -> Option<Vec<u8>> {
        if self.encoding == RAW_ENCODING {
            return Some(self.data.clone());
        }
        kind_named(&self.schema)?.from_json(self.json()?).ok()
    }
}

/// Where a file stops being readable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Damage {
    /// Byte offset of the first record that could not be read.
    pub offset: u64,
    /// File length.
    pub len: u64,
    /// What was wrong there.
    pub reason: String,
}

impl std::fmt::Display for Damage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} at byte {} of {} (read up to there)",
            self.reason, self.offset, self.len
        )
    }
}

/// A recording as read: its messages in file order and, if the file is damaged, where.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// The messages read.
    pub messages: Vec<Recorded>,
    /// Where it stops being readable, if it does.
    pub damage: Option<Damage>,
}

const OP_FOOTER: u8 = 0x02;
const OP_DATA_END: u8 = 0x0F;

#[derive(Default)]
struct Links {
    schemas: HashMap<u16, String>,
    channels: HashMap<u16, (String, String, String)>,
}

impl Links {
    /// Takes one record; messages go to `out`.
    fn take(&mut self, record: Record, out: &mut Vec<Recorded>) -> std::result::Result<(), String> {
        match record {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = if c.schema_id == 0 {
                    String::new()
                } else {
                    self.schemas.get(&c.schema_id).cloned().ok_or(format!(
                        "channel {} names unknown schema {}",
                        c.id, c.schema_id
                    ))?
                };
                self.channels
                    .insert(c.id, (c.topic, schema, c.message_encoding));
            }
            Record::Message { header, data } => {
                let (topic, schema, encoding) = self
                    .channels
                    .get(&header.channel_id)
                    .ok_or(format!("message on unknown channel {}", header.channel_id))?;
                out.push(Recorded {
                    topic: topic.clone(),
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    schema: schema.clone(),
                    encoding: encoding.clone(),
                    data: data.into_owned(),
                });
            }
            _ => {}
        }
        Ok(())
    }
}

/// The records of one chunk: decompressed, checked against the chunk's CRC, then walked.
fn chunk(
    header: &mcap::records::ChunkHeader,
    data: &[u8],
    links: &mut Links,
    out: &mut Vec<Recorded>,
) -> std::result::Result<(), String> {
    let size = usize::try_from(header.uncompressed_size).map_err(|e| e.to_string())?;
    let raw = match header.compression.as_str() {
        "" => data.to_vec(),
        "zstd" => zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"))?,
        other => return Err(format!("compression `{other}` is not supported")),
    };
    if raw.len() != size {
        return Err(format!(
            "{} bytes decompressed, {size} announced",
            raw.len()
        ));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&raw);
        if crc != header.uncompressed_crc {
            return Err(format!(
                "CRC {crc:08x}, the chunk says {:08x}",
                header.uncompressed_crc
            ));
        }
    }
    let mut pos = 0;
    while pos < raw.len() {
        let (op, body) = framed(&raw, pos).ok_or(format!("inner record at {pos} is cut off"))?;
        let record = mcap::parse_record(op, body)
            .map_err(|e| format!("inner record (opcode {op:#04x}) at {pos}: {e}"))?;
        links.take(record, out)?;
        pos += 9 + body.len();
    }
    Ok(())
}

/// The record at `pos`: opcode and body, if the bytes hold all of it.
fn framed(bytes: &[u8], pos: usize) -> Option<(u8, &[u8])> {
    let op = *bytes.get(pos)?;
    let len = u64::from_le_bytes(bytes.get(pos + 1..pos + 9)?.try_into().ok()?);
    let end = pos
        .checked_add(9)?
        .checked_add(usize::try_from(len).ok()?)?;
    Some((op, bytes.get(pos + 9..end)?))
}

/// Reads a recording record by record, so that damage is located: a file cut short (a killed
/// recorder) or corrupted reads up to the first bad record, and [`Recording::damage`] says at
/// which byte and why. A file that is not MCAP at all is an error.
pub fn read(path: &Path) -> Result<Recording> {
    let bytes = std::fs::read(path).map_err(|source| Error::Io {
        path: path.to_owned(),
        source,
    })?;
    if !bytes.starts_with(mcap::MAGIC) {
        return Err(Error::NotMcap {
            path: path.to_owned(),
        });
    }
    let len = bytes.len() as u64;
    let mut recording = Recording::default();
    let mut links = Links::default();
    let mut pos = mcap::MAGIC.len();
    let damage = |offset: usize, reason: String| {
        Some(Damage {
            offset: offset as u64,
            len,
            reason,
        })
    };
    loop {
        if pos == bytes.len() {
            recording.damage = damage(pos, "the file ends without a footer".into());
            break;
        }
        if bytes.len() - pos < 9 {
            recording.damage = damage(pos, "a record header is cut off".into());
            break;
        }
        let op = bytes[pos];
        let body_len = u64::from_le_bytes(bytes[pos + 1..pos + 9].try_into().expect("8 bytes"));
        let available = (bytes.len() - pos - 9) as u64;
        if body_len > available {
            recording.damage = damage(
                pos,
                format!(
                    "record (opcode {op:#04x}) of {body_len} bytes is cut off ({available} present)"
                ),
            );
            break;
        }
        if op == OP_FOOTER || op == OP_DATA_END {
            // the data section is complete; the summary only indexes it
            break;
        }
        let body = &bytes[pos + 9..pos + 9 + body_len as usize];
        let result = match mcap::parse_record(op, body) {
            Err(e) => Err(format!("record (opcode {op:#04x}) does not parse: {e}")),
            Ok(Record::Chunk { header, data }) => {
                // a chunk counts whole or not at all
                let mut messages = Vec::new();
                chunk(&header, &data, &mut links, &mut messages)
                    .map(|()| recording.messages.extend(messages))
                    .map_err(|e| format!("chunk is damaged: {e}"))
            }
            Ok(r) => links.take(r, &mut recording.messages),
        };
        if let Err(reason) = result {
            recording.damage = damage(pos, reason);
            break;
        }
        pos += 9 + body_len as usize;
    }
    Ok(recording)
}
