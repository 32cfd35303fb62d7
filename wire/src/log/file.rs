//! The MCAP file itself: writing a log (profile ros2, every channel registered up front,
//! chunks finished on demand so that a crash loses only the open chunk), reading one back
//! linearly (a file cut short reads up to its last whole chunk), and recovering a cut file.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata, Record};

use super::codec::{check_decodes, Assembler, Encoder, LogMessage, Topic, TOPICS};
use super::ros::{schema, schema_name};

#[derive(Debug, thiserror::Error)]
pub enum LogError {
    #[error("{path}: {cause}")]
    Io {
        path: PathBuf,
        cause: std::io::Error,
    },
    #[error("{path}: {cause}")]
    Mcap {
        path: PathBuf,
        cause: mcap::McapError,
    },
    #[error("{path}: not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap { path: PathBuf },
    #[error("{path}: message {index} ({topic}, log time {log_time} ns): {cause}")]
    Decode {
        path: PathBuf,
        index: usize,
        topic: String,
        log_time: u64,
        cause: Box<super::codec::DecodeError>,
    },
}

/// Writes the log of one run.
pub struct LogWriter<W: Write + Seek = BufWriter<File>> {
    writer: mcap::Writer<W>,
    channels: Vec<(Topic, u16)>,
    encoder: Encoder,
    path: PathBuf,
}

impl LogWriter {
    pub fn create(path: &Path, class_names: Vec<String>) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.into(),
            cause: source,
        })?;
        Self::new(BufWriter::new(file), path, class_names)
    }
}

impl<W: Write + Seek> LogWriter<W> {
    pub fn new(w: W, path: &Path, class_names: Vec<String>) -> Result<Self, LogError> {
        let err = |source| LogError::Mcap {
            path: path.into(),
            cause: source,
        };
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("vantage ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .create(w)
            .map_err(err)?;
        let mut channels = Vec::new();
        let mut schemas: Vec<(&str, u16)> = Vec::new();
        for topic in TOPICS {
            let schema_id = match schemas.iter().find(|(t, _)| *t == topic.ty) {
                Some((_, id)) => *id,
                None => {
                    let id = writer
                        .add_schema(
                            &schema_name(topic.ty),
                            "ros2msg",
                            schema(topic.ty).as_bytes(),
                        )
                        .map_err(err)?;
                    schemas.push((topic.ty, id));
                    id
                }
            };
            let id = writer
                .add_channel(schema_id, topic.name, "cdr", &BTreeMap::new())
                .map_err(err)?;
            channels.push((*topic, id));
        }
        Ok(Self {
            writer,
            channels,
            encoder: Encoder::new(class_names),
            path: path.into(),
        })
    }

    fn err(&self, source: mcap::McapError) -> LogError {
        LogError::Mcap {
            path: self.path.clone(),
            cause: source,
        }
    }

    /// A metadata record (the graph file, a stage's parameters).
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        self.writer
            .write_metadata(&Metadata {
                name: name.into(),
                metadata: entries,
            })
            .map_err(|e| self.err(e))
    }

    /// One message on its channels; the MCAP sequence is the message's seq, `publish_time`
    /// its `publish_ns`, `log_time` when the recorder received it.
    pub fn write(&mut self, msg: &LogMessage, log_time_ns: u64) -> Result<(), LogError> {
        let stamp = *msg.stamp();
        for (topic, bytes) in self.encoder.encode(msg) {
            let channel_id = self
                .channels
                .iter()
                .find(|(t, _)| *t == topic)
                .map(|(_, id)| *id)
                .expect("every topic is registered in new()");
            self.writer
                .write_to_known_channel(
                    &MessageHeader {
                        channel_id,
                        sequence: stamp.seq as u32,
                        log_time: log_time_ns,
                        publish_time: stamp.publish_ns,
                    },
                    &bytes,
                )
                .map_err(|e| self.err(e))?;
        }
        Ok(())
    }

    /// Ends the open chunk and pushes it to the file: what is written so far survives a crash.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(|e| self.err(e))
    }

    /// Writes the summary and index; the file is complete.
    pub fn finish(mut self) -> Result<(), LogError> {
        self.writer.finish().map_err(|e| self.err(e))?;
        Ok(())
    }
}

/// A log read back.
#[derive(Debug, Default)]
pub struct Log {
    /// In file order, with the time the recorder received each.
    pub messages: Vec<(u64, LogMessage)>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Records per topic, every one of which decoded.
    pub records: BTreeMap<String, usize>,
    /// Why reading stopped before the end, for a file cut short.
    pub cut_short: Option<String>,
}

impl Log {
    /// The messages of one service (`scan`, `segments`, …), in order.
    pub fn of<'a>(&'a self, service: &'a str) -> impl Iterator<Item = &'a LogMessage> + 'a {
        self.messages
            .iter()
            .map(|(_, m)| m)
            .filter(move |m| m.service() == service)
    }
}

/// The file's bytes, which must at least start as an MCAP file does (anything after that may
/// be cut short).
fn read_bytes(path: &Path) -> Result<Vec<u8>, LogError> {
    let bytes = std::fs::read(path).map_err(|source| LogError::Io {
        path: path.into(),
        cause: source,
    })?;
    check_magic(&bytes, path)?;
    Ok(bytes)
}

/// Whether these bytes start as an MCAP file does.
pub fn is_mcap(bytes: &[u8]) -> bool {
    bytes.starts_with(mcap::MAGIC)
}

fn check_magic(bytes: &[u8], path: &Path) -> Result<(), LogError> {
    if is_mcap(bytes) {
        Ok(())
    } else {
        Err(LogError::NotMcap { path: path.into() })
    }
}

/// Reads a log linearly, decoding every record (the display-only channels too). A file cut
/// short reads up to the damage, which `cut_short` describes; a record that does not decode is
/// an error naming it.
pub fn read_log(path: &Path) -> Result<Log, LogError> {
    let bytes = read_bytes(path)?;
    parse_log(&bytes, path)
}

/// A field of a record body, as far as its length goes.
#[derive(Clone, Copy)]
enum Field {
    /// Fixed size.
    N(usize),
    /// A u32 length, then that many bytes (a string, a byte array, a map of fixed entries).
    Len32,
    /// A u64 length, then that many bytes.
    Len64,
    /// A u32 byte length, then string pairs within it.
    StringMap,
    /// A u32 byte length, then entries of this many bytes, read whole until the length is
    /// reached (so the last may run past it, as the mcap crate reads them).
    Entries(usize),
    /// The rest of the body.
    Rest,
}

/// The fields of each record type of the MCAP spec whose lengths the mcap crate trusts.
fn layout(opcode: u8) -> &'static [Field] {
    use Field::*;
    match opcode {
        0x01 => &[Len32, Len32],                        // header
        0x02 => &[N(8), N(8), N(4)],                    // footer
        0x03 => &[N(2), Len32, Len32, Len32],           // schema
        0x04 => &[N(2), N(2), Len32, Len32, StringMap], // channel
        0x05 => &[N(2), N(4), N(8), N(8), Rest],        // message
        0x07 => &[N(2), Entries(16)],                   // message index
        0x08 => &[N(8), N(8), N(8), N(8), Entries(10), N(8), Len32, N(8), N(8)], // chunk index
        0x09 => &[N(8), N(8), Len32, Len32, Len64, N(4)], // attachment
        0x0A => &[N(8), N(8), N(8), N(8), N(8), Len32, Len32], // attachment index
        0x0B => &[N(8), N(2), N(4), N(4), N(4), N(4), N(8), N(8), Entries(10)], // statistics
        0x0C => &[Len32, StringMap],                    // metadata
        0x0D => &[N(8), N(8), Len32],                   // metadata index
        0x0E => &[N(1), N(8), N(8)],                    // summary offset
        0x0F => &[N(4)],                                // data end
        _ => &[Rest],
    }
}

/// Whether every length in a record body stays inside it.
fn body_fits(opcode: u8, body: &[u8]) -> bool {
    let len_at = |at: usize, n: usize| -> Option<usize> {
        let b = body.get(at..at + n)?;
        Some(if n == 4 {
            u32::from_le_bytes(b.try_into().ok()?) as usize
        } else {
            usize::try_from(u64::from_le_bytes(b.try_into().ok()?)).ok()?
        })
    };
    let mut at = 0usize;
    for f in layout(opcode) {
        let next = match *f {
            Field::N(n) => at.checked_add(n),
            Field::Len32 => len_at(at, 4).and_then(|n| (at + 4).checked_add(n)),
            Field::Len64 => len_at(at, 8).and_then(|n| (at + 8).checked_add(n)),
            Field::StringMap => len_at(at, 4).and_then(|n| {
                let end = (at + 4).checked_add(n)?;
                let mut p = at + 4;
                while p < end {
                    let k = len_at(p, 4)?;
                    p = (p + 4).checked_add(k)?;
                    let v = len_at(p, 4)?;
                    p = (p + 4).checked_add(v)?;
                }
                (p == end).then_some(end)
            }),
            Field::Entries(k) => {
                len_at(at, 4).and_then(|n| (at + 4).checked_add(n.div_ceil(k).checked_mul(k)?))
            }
            Field::Rest => Some(body.len()),
        };
        match next {
            Some(n) if n <= body.len() => at = n,
            _ => return false,
        }
    }
    true
}

/// Where the last whole, sound record inside a chunk cut short ends (as an offset in the file;
/// `body` starts at `base`); `None` when not even one is there, or the chunk is compressed.
fn partial_chunk(
    body: &[u8],
    base: usize,
    whole: &dyn Fn(&[u8]) -> Option<usize>,
) -> Option<usize> {
    let compression = u32::from_le_bytes(body.get(28..32)?.try_into().ok()?) as usize;
    if compression != 0 {
        return None;
    }
    let start = 32 + 8;
    // Within what is there of the records section, and never past its declared length.
    let declared = usize::try_from(u64::from_le_bytes(body.get(32..40)?.try_into().ok()?)).ok()?;
    let records = body.get(start..)?;
    let records = &records[..declared.min(records.len())];
    let mut at = 0;
    while let Some(n) = records.get(at..).and_then(whole) {
        at += n;
    }
    (at > 0).then_some(base + start + at)
}

/// Whether every record in `b` (the records of a chunk; `base` is where `b` starts in the
/// file, for the message) has a declared length inside `b`, every length inside it fitting the
/// record, and no chunk inside; the error names the first that does not.
pub(crate) fn records_fit(b: &[u8], base: usize) -> Result<(), String> {
    let u64_at = |b: &[u8], at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    let mut at = 0usize;
    while at < b.len() {
        let len =
            u64_at(b, at + 1).ok_or(format!("byte {}: a record header cut short", base + at))?;
        let room = (b.len() - at - 9) as u64;
        if b.len() - at < 9 || len > room {
            return Err(format!(
                "byte {}: a record declares {len} bytes, {room} follow",
                base + at
            ));
        }
        // The spec puts chunks at the top level only; the mcap crate would parse a chunk's
        // header inside one unchecked (it asked for 4 GiB for the compression string of a
        // nested chunk: found by the mcap fuzz target).
        if b[at] == 0x06 {
            return Err(format!("byte {}: a chunk inside a chunk", base + at));
        }
        if !body_fits(b[at], &b[at + 9..at + 9 + len as usize]) {
            return Err(format!("byte {}: a corrupt record", base + at));
        }
        at += 9 + len as usize;
    }
    Ok(())
}

/// The longest prefix of an MCAP file whose records (and, in an uncompressed chunk, the
/// records inside it) all fit in the bytes there are, with every length inside each record
/// fitting the record, and why it ends early. The mcap crate trusts declared lengths (it
/// overflowed an offset, and allocated 4 GiB for a string, on corrupt input found by fuzzing),
/// so it only ever sees this prefix.
pub(crate) fn sane_prefix(bytes: &[u8]) -> (usize, Option<String>) {
    let u64_at = |b: &[u8], at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    let u32_at = |b: &[u8], at: usize| -> Option<u32> {
        Some(u32::from_le_bytes(b.get(at..at + 4)?.try_into().ok()?))
    };
    // The size of the whole, sound record at the start of `b`, if there is one.
    let walk_one = |b: &[u8]| -> Option<usize> {
        let len = usize::try_from(u64_at(b, 1)?).ok()?;
        let end = 9usize.checked_add(len)?;
        (end <= b.len() && b[0] != 0x06 && body_fits(b[0], &b[9..end])).then_some(end)
    };
    let mut at = mcap::MAGIC.len();
    while at + 9 <= bytes.len() {
        let opcode = bytes[at];
        let len = u64_at(bytes, at + 1).unwrap_or(u64::MAX);
        let room = (bytes.len() - at - 9) as u64;
        if len > room {
            let why = format!("byte {at}: a record declares {len} bytes, {room} follow");
            // A chunk cut short (a crash): the whole records at its start are still read.
            if opcode == 0x06 && len < 1 << 40 {
                if let Some(end) = partial_chunk(&bytes[at + 9..], at + 9, &walk_one) {
                    return (end, Some(why));
                }
            }
            return (at, Some(why));
        }
        let body = &bytes[at + 9..at + 9 + len as usize];
        if opcode != 0x06 && !body_fits(opcode, body) {
            return (
                at,
                Some(format!(
                    "byte {at}: a corrupt record (opcode {opcode:#04x})"
                )),
            );
        }
        if opcode == 0x06 {
            // A chunk: start, end, uncompressed size (u64 each), crc (u32), compression
            // (string), records length (u64), records.
            let inner = u32_at(body, 28).and_then(|n| {
                let compression_end = 32usize.checked_add(n as usize)?;
                let compressed = n != 0;
                let records_len = u64_at(body, compression_end)? as usize;
                let start = compression_end + 8;
                let records = body.get(start..start.checked_add(records_len)?)?;
                Some((compressed, records, at + 9 + start))
            });
            match inner {
                Some((false, records, base)) => {
                    if let Err(why) = records_fit(records, base) {
                        return (at, Some(why));
                    }
                }
                // Compressed chunks are not read here at all (the mcap crate is built without
                // compression): it says so itself.
                Some((true, _, _)) => {}
                None => {
                    return (
                        at,
                        Some(format!("byte {at}: a chunk whose header is corrupt")),
                    )
                }
            }
        }
        at += 9 + len as usize;
    }
    (bytes.len(), None)
}

pub fn parse_log(bytes: &[u8], path: &Path) -> Result<Log, LogError> {
    check_magic(bytes, path)?;
    let mut log = Log::default();
    let (sane, why) = sane_prefix(bytes);
    let bytes = &bytes[..sane];
    let records = mcap::read::ChunkFlattener::new(bytes).map_err(|source| LogError::Mcap {
        path: path.into(),
        cause: source,
    })?;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut assembler = Assembler::default();
    let mut index = 0;
    for record in records {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                log.cut_short = Some(why.clone().unwrap_or_else(|| e.to_string()));
                break;
            }
        };
        match record {
            Record::Channel(c) => {
                topics.insert(c.id, c.topic);
            }
            Record::Metadata(m) => {
                log.metadata.insert(m.name, m.metadata);
            }
            Record::Message { header, data } => {
                let topic = topics.get(&header.channel_id).cloned().unwrap_or_default();
                let fail = |source| LogError::Decode {
                    path: path.into(),
                    index,
                    topic: topic.clone(),
                    log_time: header.log_time,
                    cause: Box::new(source),
                };
                check_decodes(&topic, &data).map_err(fail)?;
                if let Some(m) = assembler
                    .push(&topic, header.sequence, &data)
                    .map_err(fail)?
                {
                    log.messages.push((header.log_time, m));
                }
                *log.records.entry(topic).or_default() += 1;
                index += 1;
            }
            _ => {}
        }
    }
    Ok(log)
}

/// What `recover` kept.
#[derive(Debug)]
pub struct Recovered {
    pub messages: usize,
    pub metadata: usize,
    /// Why the input stopped early; `None` when it was whole.
    pub cut_short: Option<String>,
}

/// Copies every readable record of a log cut short (schemas, channels, messages, metadata)
/// into a new, complete file.
pub fn recover(input: &Path, output: &Path) -> Result<Recovered, LogError> {
    let bytes = read_bytes(input)?;
    let in_err = |source| LogError::Mcap {
        path: input.into(),
        cause: source,
    };
    let out_err = |source| LogError::Mcap {
        path: output.into(),
        cause: source,
    };
    let file = File::create(output).map_err(|source| LogError::Io {
        path: output.into(),
        cause: source,
    })?;
    let mut writer = mcap::WriteOptions::new()
        .profile("ros2")
        .compression(None)
        .create(BufWriter::new(file))
        .map_err(out_err)?;
    let mut schemas: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channels: BTreeMap<u16, u16> = BTreeMap::new();
    let mut done = Recovered {
        messages: 0,
        metadata: 0,
        cut_short: None,
    };
    let (sane, why) = sane_prefix(&bytes);
    for record in mcap::read::ChunkFlattener::new(&bytes[..sane]).map_err(in_err)? {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                done.cut_short = Some(why.clone().unwrap_or_else(|| e.to_string()));
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                let id = writer
                    .add_schema(&header.name, &header.encoding, &data)
                    .map_err(out_err)?;
                schemas.insert(header.id, id);
            }
            Record::Channel(c) => {
                let schema_id = schemas.get(&c.schema_id).copied().unwrap_or(0);
                let id = writer
                    .add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(out_err)?;
                channels.insert(c.id, id);
            }
            Record::Message { header, data } => {
                // A message of a channel that was never declared cannot be placed: skipped.
                if let Some(&channel_id) = channels.get(&header.channel_id) {
                    writer
                        .write_to_known_channel(
                            &MessageHeader {
                                channel_id,
                                ..header
                            },
                            &data,
                        )
                        .map_err(out_err)?;
                    done.messages += 1;
                }
            }
            Record::Metadata(m) => {
                writer.write_metadata(&m).map_err(out_err)?;
                done.metadata += 1;
            }
            _ => {}
        }
    }
    writer.finish().map_err(out_err)?;
    Ok(done)
}
