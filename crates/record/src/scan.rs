//! Reads an MCAP file record by record, in file order, from the start and without its
//! summary, so that it works the same on a complete file and on one whose writer was
//! killed (no summary, no footer, a dangling placeholder chunk).
//!
//! The walk checks every top-level record's length against the bytes left before
//! reading it, so a truncated tail (the placeholder chunk's length is `u64::MAX`, or a
//! record cut by the kill) ends the walk instead of allocating or failing half-way. A
//! chunk is decompressed and its CRC checked before any of its records are handed out:
//! a chunk is delivered whole or not at all. Memory is bounded by the largest record.

use mcap::records::{self, op, Metadata, Record};
use mcap::{Attachment, Channel, Message, Schema, MAGIC};
use std::borrow::Cow;
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;
use std::sync::Arc;

/// What the walk found, in file order.
pub enum Event {
    Header(records::Header),
    Schema(Arc<Schema<'static>>),
    Channel(Arc<Channel<'static>>),
    Message(Message<'static>),
    Metadata(Metadata),
    Attachment(Attachment<'static>),
}

/// How the walk ended.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScanReport {
    /// The data section ended with a DataEnd record: the file was finished.
    pub complete: bool,
    /// Why the walk stopped early (truncation, damage); `None` if complete.
    pub stopped: Option<String>,
    /// Byte offset up to which records were read.
    pub valid_bytes: u64,
    pub messages: u64,
    pub chunks: u64,
    /// Chunks that were complete records but did not decode (bad CRC, bad data).
    pub damaged_chunks: u64,
}

/// Why a file could not be walked at all.
#[derive(Debug, thiserror::Error)]
pub enum ScanError {
    #[error("cannot read {0}: {1}")]
    Io(String, std::io::Error),
    #[error("{0} is not an MCAP file (bad magic)")]
    NotMcap(String),
    /// The callback asked to stop.
    #[error("{0}")]
    Stopped(String),
}

/// Size of a record's opcode and length prefix.
const RECORD_PREFIX: u64 = 9;

#[derive(Default)]
struct Links {
    schemas: HashMap<u16, Arc<Schema<'static>>>,
    channels: HashMap<u16, Arc<Channel<'static>>>,
}

impl Links {
    /// A Schema or Channel record (possibly repeated, inside chunks) as an event, the
    /// first time it is seen.
    fn link(&mut self, record: Record<'_>) -> Result<Option<Event>, String> {
        match record {
            Record::Schema { header, data } => {
                if header.id == 0 || self.schemas.contains_key(&header.id) {
                    return Ok(None);
                }
                let schema = Arc::new(Schema {
                    id: header.id,
                    name: header.name,
                    encoding: header.encoding,
                    data: Cow::Owned(data.into_owned()),
                });
                self.schemas.insert(header.id, schema.clone());
                Ok(Some(Event::Schema(schema)))
            }
            Record::Channel(c) => {
                if self.channels.contains_key(&c.id) {
                    return Ok(None);
                }
                let schema = match c.schema_id {
                    0 => None,
                    id => Some(
                        self.schemas
                            .get(&id)
                            .cloned()
                            .ok_or_else(|| format!("channel {} uses unknown schema {id}", c.id))?,
                    ),
                };
                let channel = Arc::new(Channel {
                    id: c.id,
                    topic: c.topic,
                    schema,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                });
                self.channels.insert(c.id, channel.clone());
                Ok(Some(Event::Channel(channel)))
            }
            Record::Message { header, data } => {
                let channel = self
                    .channels
                    .get(&header.channel_id)
                    .cloned()
                    .ok_or_else(|| format!("message on unknown channel {}", header.channel_id))?;
                Ok(Some(Event::Message(Message {
                    channel,
                    sequence: header.sequence,
                    log_time: header.log_time,
                    publish_time: header.publish_time,
                    data: Cow::Owned(data.into_owned()),
                })))
            }
            _ => Ok(None),
        }
    }
}

/// Walks `path`, calling `on_event` for each schema, channel, message, metadata and
/// attachment in file order. `on_event` may stop the walk with an error message.
pub fn scan(
    path: &Path,
    mut on_event: impl FnMut(Event) -> Result<(), String>,
) -> Result<ScanReport, ScanError> {
    let name = path.display().to_string();
    let file = File::open(path).map_err(|e| ScanError::Io(name.clone(), e))?;
    let len = file
        .metadata()
        .map_err(|e| ScanError::Io(name.clone(), e))?
        .len();
    let mut reader = BufReader::with_capacity(1 << 16, file);
    let mut magic = [0u8; 8];
    if len < MAGIC.len() as u64
        || reader.read_exact(&mut magic).is_err()
        || magic.as_slice() != MAGIC
    {
        return Err(ScanError::NotMcap(name));
    }
    let mut report = ScanReport {
        valid_bytes: MAGIC.len() as u64,
        ..Default::default()
    };
    let mut links = Links::default();
    let mut position = MAGIC.len() as u64;
    loop {
        if position == len {
            report.stopped = Some("the file ends without a DataEnd record (writer killed?)".into());
            break;
        }
        if len - position < RECORD_PREFIX {
            report.stopped = Some(format!(
                "the file ends inside a record header at byte {position}"
            ));
            break;
        }
        let mut prefix = [0u8; RECORD_PREFIX as usize];
        reader
            .read_exact(&mut prefix)
            .map_err(|e| ScanError::Io(name.clone(), e))?;
        let opcode = prefix[0];
        let length = u64::from_le_bytes(prefix[1..].try_into().expect("8 bytes"));
        let available = len - position - RECORD_PREFIX;
        if length > available {
            report.stopped = Some(if length == u64::MAX {
                format!("unfinished chunk at byte {position} (writer killed while it was open)")
            } else {
                format!(
                    "record 0x{opcode:02x} at byte {position} needs {length} bytes, {available} left (truncated)"
                )
            });
            break;
        }
        let mut body = vec![0u8; length as usize];
        reader
            .read_exact(&mut body)
            .map_err(|e| ScanError::Io(name.clone(), e))?;
        position += RECORD_PREFIX + length;
        if opcode == op::DATA_END {
            report.complete = true;
            report.valid_bytes = position;
            break;
        }
        if opcode == op::FOOTER {
            report.stopped = Some(format!("footer without DataEnd at byte {position}"));
            break;
        }
        let events = match records_of(opcode, &body, &mut links, &mut report) {
            Ok(events) => events,
            Err(reason) => {
                report.stopped = Some(format!(
                    "{reason} (record at byte {})",
                    position - length - RECORD_PREFIX
                ));
                break;
            }
        };
        for event in events {
            if matches!(event, Event::Message(_)) {
                report.messages += 1;
            }
            on_event(event).map_err(ScanError::Stopped)?;
        }
        report.valid_bytes = position;
    }
    Ok(report)
}

/// The events of one complete top-level record. A damaged chunk yields nothing (and is
/// counted); a damaged top-level record other than a chunk stops the walk.
fn records_of(
    opcode: u8,
    body: &[u8],
    links: &mut Links,
    report: &mut ScanReport,
) -> Result<Vec<Event>, String> {
    let record = mcap::parse_record(opcode, body).map_err(|e| e.to_string())?;
    let mut events = Vec::new();
    match record {
        Record::Header(h) => events.push(Event::Header(h)),
        Record::Metadata(m) => events.push(Event::Metadata(m)),
        Record::Attachment { header, data, .. } => events.push(Event::Attachment(Attachment {
            log_time: header.log_time,
            create_time: header.create_time,
            name: header.name,
            media_type: header.media_type,
            data: Cow::Owned(data.into_owned()),
        })),
        Record::Chunk { header, data } => {
            report.chunks += 1;
            // Decode the whole chunk first (the reader checks its CRC at the end), so a
            // damaged chunk hands out nothing.
            let inner: Result<Vec<Record<'static>>, String> =
                match mcap::read::ChunkReader::new(header, &data) {
                    Ok(reader) => reader
                        .map(|r| r.map(|r| r.into_owned()).map_err(|e| e.to_string()))
                        .collect(),
                    Err(e) => Err(e.to_string()),
                };
            match inner {
                Ok(records) => {
                    // Link on a copy first: a chunk referring to unknown channels is
                    // damaged as a whole.
                    for r in records {
                        match links.link(r) {
                            Ok(Some(e)) => events.push(e),
                            Ok(None) => {}
                            Err(_) => {
                                report.damaged_chunks += 1;
                                events.retain(|e| !matches!(e, Event::Message(_)));
                                return Ok(events);
                            }
                        }
                    }
                }
                Err(_) => report.damaged_chunks += 1,
            }
        }
        other => {
            if let Some(e) = links.link(other)? {
                events.push(e);
            }
        }
    }
    Ok(events)
}
