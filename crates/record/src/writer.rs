//! Writing sessions to MCAP the way rosbag2's MCAP storage plugin does, so that
//! `ros2 bag info/play`, Foxglove and the Python readers take the files as they are.
//!
//! - [`BagWriter`]: synchronous, one file or a numbered series (`base_0.mcap`,
//!   `base_1.mcap`, ... split by size or duration like `ros2 bag record
//!   --max-bag-size/--max-bag-duration`). Used by `centroidal replay` and by the
//!   recorder thread.
//! - [`Recorder`]: the node's recorder. [`Recorder::record_cdr`] only hands the payload
//!   to a bounded queue and returns at once; the file I/O runs on its own thread. A full
//!   queue drops the message (counted) instead of blocking the caller or growing memory,
//!   and an I/O error (disk full, unwritable path) is reported once, after which
//!   messages are dropped.
//!
//! What a file holds (docs/recordings.md, "File layout"): Header profile `ros2`; one
//! Schema per type (`pkg/msg/Type`, encoding `ros2msg`, the `.msg` text with its
//! dependencies); one Channel per topic (`cdr`, metadata `offered_qos_profiles`);
//! Messages whose data is the full CDR payload with its 4-byte encapsulation header,
//! `log_time` = receive (or send) time and `publish_time` = the sender's source
//! timestamp; zstd-compressed chunks, closed at least every `flush_interval` while
//! messages flow so that a killed process loses at most that much; a Metadata record
//! `centroidal` (crate version, git revision, the node's parameters) at the start of
//! every file and after every parameter change; and at the end a Metadata record
//! `rosbag2` with `serialized_metadata`, as rosbag2 writes it.
//!
//! QoS: each channel's `offered_qos_profiles` is the YAML of its writers' QoS as
//! rosbag2 records it ([`super::qos`]): the node's own QoS for what it publishes, the
//! remote writers' QoS as discovery reported them for what it receives (set per topic
//! with [`BagWriter::set_topic_qos`] before its first message). A topic without one
//! gets the empty string, which rosbag2 plays with default QoS. The `rosbag2` record
//! names the ROS distribution (`ros_distro`, and the older `ROS_DISTRO` key).
//! `topic_type_hash` (RIHS01) is omitted: computing it needs rosidl's canonical type
//! description, and rosbag2 treats a missing hash as unknown.

use super::bag_metadata;
use super::qos::{profiles_yaml, OfferedQos};
use super::schema;
use mcap::records::MessageHeader;
/// An MCAP metadata record (a name and a string map), as [`BagWriter::write_metadata`] takes it.
pub use mcap::records::Metadata;
use mcap::{Compression, WriteOptions};
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::mpsc::{self, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Channel message encoding (MCAP registry; what rosbag2 writes).
pub const MESSAGE_ENCODING: &str = "cdr";
/// Header profile of rosbag2 MCAP files.
pub const PROFILE: &str = "ros2";

/// Name of our Metadata records, and their keys.
pub const METADATA_NAME: &str = "centroidal";
pub const KEY_VERSION: &str = "centroidal_version";
pub const KEY_GIT_REVISION: &str = "git_revision";
/// Log time (ns) from which the parameters of the record apply; 0 = from the start.
pub const KEY_SINCE: &str = "since_log_time_ns";
/// Prefix of the node's parameters among the keys (`parameter.time_step`, ...).
pub const PARAMETER_PREFIX: &str = "parameter.";
/// Whether the session ran under DDS-Security (SROS2): the enclave and the
/// certificate's subject, never a key or a certificate; absent when security was off.
pub const KEY_DDS_SECURITY: &str = "dds_security";

/// rosbag2's Metadata record and its key.
pub const ROSBAG2_METADATA_NAME: &str = "rosbag2";
pub const ROSBAG2_METADATA_KEY: &str = "serialized_metadata";
pub const ROSBAG2_DISTRO_KEY: &str = "ROS_DISTRO";
/// The BagMetadata version of the `serialized_metadata` YAML: 8 (Iron) is the newest
/// whose `offered_qos_profiles` is a plain string, which every later reader still
/// accepts (it switches on the version), and Humble's reader takes too (it reads the
/// fields it knows).
pub const ROSBAG2_METADATA_VERSION: u32 = 8;

/// The revision this crate was built from, as every recording states it: the full git
/// commit id, or the crate version when built outside a git checkout
/// (crates/record/build.rs; docs/recordings.md "The `centroidal` record").
pub fn git_revision() -> &'static str {
    env!("CENTROIDAL_GIT_REVISION")
}

/// Wall-clock time in ns since the Unix epoch (the time base of rosbag2 log times).
pub fn unix_time_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// The two times of a recorded message, ns since the epoch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MessageTimes {
    /// When the message was received (subscriptions) or sent (publications).
    pub log_time: u64,
    /// When the sender published it (the DDS source timestamp), as rosbag2's send time.
    pub publish_time: u64,
}

impl MessageTimes {
    /// A message the node publishes now: sent and logged at the same instant.
    pub fn sent_now() -> Self {
        let now = unix_time_ns();
        MessageTimes {
            log_time: now,
            publish_time: now,
        }
    }

    /// A message received now, sent at `source_time` (ns) if the sender said so.
    pub fn received_now(source_time: Option<u64>) -> Self {
        let now = unix_time_ns();
        MessageTimes {
            log_time: now,
            publish_time: source_time.unwrap_or(now),
        }
    }
}

/// Why recording failed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordError {
    #[error("cannot write {path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("no ros2msg schema for message type {0:?} (known: {known})", known = schema::RECORDED_TYPES.join(", "))]
    UnknownType(String),
}

fn io_error(path: &Path, e: impl std::error::Error) -> RecordError {
    // The mcap writer's errors hide the OS error ("No space left on device") in their
    // source: name every cause, so the log and the trajectories say what happened.
    let mut message = e.to_string();
    let mut source = e.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message = format!("{message}: {text}");
        }
        source = cause.source();
    }
    RecordError::Io {
        path: path.to_path_buf(),
        message,
    }
}

/// Where the files go.
#[derive(Debug, Clone, PartialEq)]
pub enum FileNaming {
    /// Exactly this file; no splitting.
    Single(PathBuf),
    /// `<base>_0.mcap`, `<base>_1.mcap`, ... (a trailing `.mcap` on `base` is dropped),
    /// as rosbag2 names the files of a bag.
    Numbered(PathBuf),
}

impl FileNaming {
    fn path(&self, index: usize) -> PathBuf {
        match self {
            FileNaming::Single(p) => p.clone(),
            FileNaming::Numbered(base) => {
                let base = if base.extension().is_some_and(|e| e == "mcap") {
                    base.with_extension("")
                } else {
                    base.clone()
                };
                let name = base
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_else(|| "session".into());
                base.with_file_name(format!("{name}_{index}.mcap"))
            }
        }
    }
}

/// How files are written.
#[derive(Debug, Clone)]
pub struct BagOptions {
    pub naming: FileNaming,
    /// Start a new file once the current one holds this many bytes (0 = never); checked
    /// before each message, so a file overshoots by at most one message and the
    /// compressed part of the open chunk.
    pub max_bytes: u64,
    /// Start a new file once the current one spans this many seconds of log time (0 =
    /// never).
    pub max_seconds: f64,
    /// Uncompressed bytes after which a chunk is closed even before the flush timer.
    pub chunk_size: u64,
    pub compression: Option<Compression>,
    /// The node's parameters, written into every file's `centroidal` record.
    pub parameters: BTreeMap<String, String>,
    /// The ROS distribution the writer was built for (`ros_distro` of the rosbag2
    /// metadata), e.g. "jazzy"; empty when unknown.
    pub ros_distro: String,
    /// Offered QoS per topic, for the channels created from then on.
    pub topic_qos: BTreeMap<String, Vec<OfferedQos>>,
    /// [`KEY_DDS_SECURITY`] of the `centroidal` record; empty: not written.
    pub dds_security: String,
}

impl BagOptions {
    pub fn new(naming: FileNaming) -> Self {
        BagOptions {
            naming,
            max_bytes: 0,
            max_seconds: 0.0,
            chunk_size: 1024 * 1024,
            compression: Some(Compression::Zstd),
            parameters: BTreeMap::new(),
            ros_distro: String::new(),
            topic_qos: BTreeMap::new(),
            dds_security: String::new(),
        }
    }

    fn split_enabled(&self) -> bool {
        matches!(self.naming, FileNaming::Numbered(_))
            && (self.max_bytes > 0 || self.max_seconds > 0.0)
    }
}

/// A `File` that remembers how many bytes it holds, for size-based splitting (the mcap
/// writer owns the stream, so the size is shared through an atomic).
struct SizeTrackingFile {
    file: File,
    position: u64,
    size: Arc<AtomicU64>,
}

impl Write for SizeTrackingFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.file.write(buf)?;
        self.position += n as u64;
        self.size.fetch_max(self.position, Ordering::Relaxed);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Seek for SizeTrackingFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.position = self.file.seek(pos)?;
        Ok(self.position)
    }
}

type McapWriter = mcap::Writer<BufWriter<SizeTrackingFile>>;

#[derive(Debug, Clone, Default)]
struct TopicCount {
    type_name: String,
    /// The channel's `offered_qos_profiles`.
    qos: String,
    messages: u64,
}

/// One open file.
struct OpenFile {
    path: PathBuf,
    writer: McapWriter,
    size: Arc<AtomicU64>,
    /// (topic, type) -> channel id
    channels: HashMap<(String, String), u16>,
    sequences: HashMap<u16, u32>,
    topics: BTreeMap<String, TopicCount>,
    first_log_time: Option<u64>,
    last_log_time: u64,
    messages: u64,
}

/// Synchronous MCAP writer of a session (see the module documentation).
pub struct BagWriter {
    options: BagOptions,
    next_index: usize,
    current: Option<OpenFile>,
    files: Vec<PathBuf>,
    parameters: BTreeMap<String, String>,
    /// `since` of the parameters now in force, repeated in each new file.
    parameters_since: u64,
}

impl BagWriter {
    /// Creates the directory if needed and opens the first file.
    pub fn create(options: BagOptions) -> Result<Self, RecordError> {
        let parameters = options.parameters.clone();
        let mut bag = BagWriter {
            options,
            next_index: 0,
            current: None,
            files: Vec::new(),
            parameters,
            parameters_since: 0,
        };
        bag.open_next()?;
        Ok(bag)
    }

    /// Every file started so far (the last one is open until [`Self::finish`]).
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }

    fn open_next(&mut self) -> Result<(), RecordError> {
        let path = self.options.naming.path(self.next_index);
        self.next_index += 1;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| io_error(&path, e))?;
        }
        let file = File::create(&path).map_err(|e| io_error(&path, e))?;
        let size = Arc::new(AtomicU64::new(0));
        let sink = BufWriter::new(SizeTrackingFile {
            file,
            position: 0,
            size: size.clone(),
        });
        let writer = WriteOptions::new()
            .profile(PROFILE)
            .library(format!(
                "centroidal {} (mcap-rust {})",
                env!("CARGO_PKG_VERSION"),
                mcap::VERSION
            ))
            .compression(self.options.compression)
            .chunk_size(Some(self.options.chunk_size))
            // No zstd worker threads: compression stays on the recorder's own thread
            // instead of competing with the planner for cores.
            .compression_threads(0)
            .create(sink)
            .map_err(|e| io_error(&path, e))?;
        self.files.push(path.clone());
        self.current = Some(OpenFile {
            path,
            writer,
            size,
            channels: HashMap::new(),
            sequences: HashMap::new(),
            topics: BTreeMap::new(),
            first_log_time: None,
            last_log_time: 0,
            messages: 0,
        });
        let record = self.parameters_record(self.parameters_since);
        self.write_metadata(&record)?;
        // Surfaces an unwritable target (disk full, /dev/full) at once instead of at
        // the first chunk.
        self.flush()
    }

    fn parameters_record(&self, since: u64) -> Metadata {
        let mut metadata = BTreeMap::from([
            (
                KEY_VERSION.to_string(),
                env!("CARGO_PKG_VERSION").to_string(),
            ),
            (KEY_GIT_REVISION.to_string(), git_revision().to_string()),
            (KEY_SINCE.to_string(), since.to_string()),
        ]);
        for (name, value) in &self.parameters {
            metadata.insert(format!("{PARAMETER_PREFIX}{name}"), value.clone());
        }
        if !self.options.dds_security.is_empty() {
            metadata.insert(
                KEY_DDS_SECURITY.to_string(),
                self.options.dds_security.clone(),
            );
        }
        Metadata {
            name: METADATA_NAME.into(),
            metadata,
        }
    }

    fn current(&mut self) -> Result<&mut OpenFile, RecordError> {
        self.current.as_mut().ok_or_else(|| RecordError::Io {
            path: self.files.last().cloned().unwrap_or_default(),
            message: "the file was already finished".into(),
        })
    }

    /// Writes one message. `payload` is the full CDR payload (encapsulation header
    /// included); `type_name` is `pkg/msg/Type` and must be one of
    /// [`schema::RECORDED_TYPES`].
    pub fn write(
        &mut self,
        topic: &str,
        type_name: &str,
        payload: &[u8],
        times: MessageTimes,
    ) -> Result<(), RecordError> {
        if self.split_due(times.log_time) {
            self.finish_current()?;
            self.open_next()?;
        }
        let key = (topic.to_string(), type_name.to_string());
        // Rendered only for a new channel, not per message.
        let new_channel = self
            .current
            .as_ref()
            .is_some_and(|f| !f.channels.contains_key(&key));
        let qos = if new_channel {
            self.options
                .topic_qos
                .get(topic)
                .map_or_else(String::new, |q| profiles_yaml(q))
        } else {
            String::new()
        };
        let file = self.current()?;
        let channel_id = match file.channels.get(&key) {
            Some(&id) => id,
            None => {
                let text = schema::ros2msg_schema(type_name)
                    .ok_or_else(|| RecordError::UnknownType(type_name.to_string()))?;
                let path = file.path.clone();
                let schema_id = file
                    .writer
                    .add_schema(type_name, schema::SCHEMA_ENCODING, text.as_bytes())
                    .map_err(|e| io_error(&path, e))?;
                let metadata = BTreeMap::from([("offered_qos_profiles".to_string(), qos.clone())]);
                let id = file
                    .writer
                    .add_channel(schema_id, topic, MESSAGE_ENCODING, &metadata)
                    .map_err(|e| io_error(&path, e))?;
                file.channels.insert(key, id);
                id
            }
        };
        let sequence = file.sequences.entry(channel_id).or_insert(0);
        let header = MessageHeader {
            channel_id,
            sequence: *sequence,
            log_time: times.log_time,
            publish_time: times.publish_time,
        };
        *sequence = sequence.wrapping_add(1);
        file.writer
            .write_to_known_channel(&header, payload)
            .map_err(|e| io_error(&file.path, e))?;
        file.first_log_time = Some(
            file.first_log_time
                .map_or(times.log_time, |t| t.min(times.log_time)),
        );
        file.last_log_time = file.last_log_time.max(times.log_time);
        file.messages += 1;
        let count = file.topics.entry(topic.to_string()).or_default();
        if new_channel {
            count.type_name = type_name.to_string();
            count.qos = qos;
        }
        count.messages += 1;
        Ok(())
    }

    /// The QoS of `topic`'s writers, stored with its channel in this and later files
    /// (a channel already in the open file keeps what it was created with).
    pub fn set_topic_qos(&mut self, topic: &str, profiles: Vec<OfferedQos>) {
        self.options.topic_qos.insert(topic.to_string(), profiles);
    }

    fn split_due(&self, log_time: u64) -> bool {
        if !self.options.split_enabled() {
            return false;
        }
        let Some(file) = &self.current else {
            return false;
        };
        let Some(first) = file.first_log_time else {
            return false; // never split an empty file
        };
        let too_big = self.options.max_bytes > 0
            && file.size.load(Ordering::Relaxed) >= self.options.max_bytes;
        let too_long = self.options.max_seconds > 0.0
            && log_time.saturating_sub(first) as f64 * 1e-9 >= self.options.max_seconds;
        too_big || too_long
    }

    /// Replaces the recorded parameters from log time `since` (ns) on, and writes them
    /// as a `centroidal` record (repeated at the start of later files).
    pub fn write_parameters(
        &mut self,
        parameters: BTreeMap<String, String>,
        since: u64,
    ) -> Result<(), RecordError> {
        self.parameters = parameters;
        self.parameters_since = since;
        let record = self.parameters_record(since);
        self.write_metadata(&record)
    }

    /// Writes any Metadata record (this closes the open chunk).
    pub fn write_metadata(&mut self, metadata: &Metadata) -> Result<(), RecordError> {
        let file = self.current()?;
        file.writer
            .write_metadata(metadata)
            .map_err(|e| io_error(&file.path, e))
    }

    /// Closes the open chunk and flushes it to the file: what was written so far
    /// survives a crash.
    pub fn flush(&mut self) -> Result<(), RecordError> {
        let file = self.current()?;
        file.writer.flush().map_err(|e| io_error(&file.path, e))
    }

    fn finish_current(&mut self) -> Result<(), RecordError> {
        let Some(mut file) = self.current.take() else {
            return Ok(());
        };
        let record = rosbag2_metadata(&file, &self.options);
        let result = file
            .writer
            .write_metadata(&record)
            .and_then(|_| file.writer.finish().map(|_| ()));
        result.map_err(|e| io_error(&file.path, e))
    }

    /// Finishes the open file (summary, footer) and returns every file written.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, RecordError> {
        self.finish_current()?;
        Ok(std::mem::take(&mut self.files))
    }
}

impl Drop for BagWriter {
    fn drop(&mut self) {
        // A complete file even when the caller forgot finish() or unwinds.
        let _ = self.finish_current();
    }
}

/// rosbag2's BagMetadata of one file (version 8, [`bag_metadata`]).
fn rosbag2_metadata(file: &OpenFile, options: &BagOptions) -> Metadata {
    let starting_time = bag_metadata::Time {
        nanoseconds_since_epoch: file.first_log_time.unwrap_or(0),
    };
    let duration = bag_metadata::Duration {
        nanoseconds: file
            .last_log_time
            .saturating_sub(starting_time.nanoseconds_since_epoch),
    };
    let name = file
        .path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let bag = bag_metadata::BagMetadata {
        version: ROSBAG2_METADATA_VERSION,
        storage_identifier: "mcap".into(),
        duration,
        starting_time,
        message_count: file.messages,
        topics_with_message_count: file
            .topics
            .iter()
            .map(|(topic, count)| bag_metadata::TopicInformation {
                topic_metadata: bag_metadata::TopicMetadata {
                    name: topic.clone(),
                    type_name: count.type_name.clone(),
                    serialization_format: MESSAGE_ENCODING.into(),
                    offered_qos_profiles: count.qos.clone(),
                    type_description_hash: String::new(),
                },
                message_count: count.messages,
            })
            .collect(),
        compression_format: String::new(),
        compression_mode: String::new(),
        relative_file_paths: vec![name.clone()],
        files: vec![bag_metadata::FileInformation {
            path: name,
            starting_time,
            duration,
            message_count: file.messages,
        }],
        custom_data: BTreeMap::new(),
        ros_distro: options.ros_distro.clone(),
    };
    Metadata {
        name: ROSBAG2_METADATA_NAME.into(),
        metadata: BTreeMap::from([
            (ROSBAG2_METADATA_KEY.to_string(), bag.to_yaml()),
            // Read by the MCAP plugin of Humble and Iron, which have no serialized_metadata.
            (ROSBAG2_DISTRO_KEY.to_string(), options.ros_distro.clone()),
        ]),
    }
}

// ---------------------------------------------------------------------------------
// The asynchronous recorder.

/// Called once, on the recorder thread, with a description of the first I/O error (and
/// once per episode of queue overflow). Keep it cheap: log it, store it.
pub type ErrorCallback = Box<dyn Fn(&str) + Send + Sync>;

/// How the node records.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    pub bag: BagOptions,
    /// Most messages waiting for the disk; more are dropped.
    pub queue_capacity: usize,
    /// Most payload bytes waiting for the disk; more are dropped.
    pub max_queued_bytes: usize,
    /// A chunk is closed (and so survives a crash) at most this long after its first
    /// message was queued.
    pub flush_interval: Duration,
}

impl RecorderOptions {
    pub fn new(bag: BagOptions) -> Self {
        RecorderOptions {
            bag,
            queue_capacity: 1024,
            max_queued_bytes: 64 * 1024 * 1024,
            flush_interval: Duration::from_secs(1),
        }
    }
}

/// A snapshot of the recorder's state.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecorderStatus {
    /// Messages in the files.
    pub written: u64,
    /// Messages not recorded: queue full, after an error, unknown type.
    pub dropped: u64,
    /// The first I/O error; recording stopped there.
    pub error: Option<String>,
    /// Every file started.
    pub files: Vec<PathBuf>,
}

enum Command {
    Message {
        topic: String,
        type_name: String,
        payload: Vec<u8>,
        times: MessageTimes,
    },
    Parameters(BTreeMap<String, String>, u64),
    TopicQos(String, Vec<OfferedQos>),
    Flush(Option<mpsc::Sender<()>>),
}

struct Shared {
    failed: AtomicBool,
    queued_bytes: AtomicUsize,
    written: AtomicU64,
    dropped: AtomicU64,
    status: Mutex<RecorderStatus>,
    on_error: Option<ErrorCallback>,
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, RecorderStatus> {
        self.status.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Records the first error, calls the callback once, and makes `record` drop.
    fn fail(&self, error: &RecordError) {
        if self.failed.swap(true, Ordering::SeqCst) {
            return;
        }
        let text = format!("recording stopped: {error}");
        self.lock().error = Some(text.clone());
        if let Some(callback) = &self.on_error {
            callback(&text);
        }
    }
}

/// Records messages to MCAP on its own thread (see the module documentation). Cheap to
/// share by reference between the node's threads (`&Recorder` is `Sync`).
pub struct Recorder {
    sender: Option<SyncSender<Command>>,
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    max_queued_bytes: usize,
}

impl Recorder {
    /// Starts the recorder thread, which opens the first file. Errors opening it come
    /// through `on_error` and [`Self::status`]; this fails only if the thread cannot be
    /// spawned.
    pub fn start(
        options: RecorderOptions,
        on_error: Option<ErrorCallback>,
    ) -> Result<Recorder, RecordError> {
        let (sender, receiver) = mpsc::sync_channel(options.queue_capacity.max(1));
        let shared = Arc::new(Shared {
            failed: AtomicBool::new(false),
            queued_bytes: AtomicUsize::new(0),
            written: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            status: Mutex::new(RecorderStatus::default()),
            on_error,
        });
        let thread_shared = shared.clone();
        let max_queued_bytes = options.max_queued_bytes;
        let thread = std::thread::Builder::new()
            .name("centroidal-recorder".into())
            .spawn(move || recorder_thread(options, receiver, thread_shared))
            .map_err(|e| RecordError::Io {
                path: PathBuf::new(),
                message: format!("cannot start the recorder thread: {e}"),
            })?;
        Ok(Recorder {
            sender: Some(sender),
            shared,
            thread: Some(thread),
            max_queued_bytes,
        })
    }

    /// Queues a message for the file and returns at once: true if it was queued, false
    /// if it was dropped (queue full, recording failed, unknown type). `payload` is the
    /// full CDR payload, as published or received (4-byte header included).
    pub fn record_cdr(
        &self,
        topic: &str,
        type_name: &str,
        payload: Vec<u8>,
        times: MessageTimes,
    ) -> bool {
        let Some(sender) = &self.sender else {
            return false;
        };
        if self.shared.failed.load(Ordering::Relaxed)
            || !schema::RECORDED_TYPES.contains(&type_name)
        {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let len = payload.len();
        let queued = self.shared.queued_bytes.fetch_add(len, Ordering::Relaxed);
        if queued + len > self.max_queued_bytes {
            self.shared.queued_bytes.fetch_sub(len, Ordering::Relaxed);
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
            return false;
        }
        let command = Command::Message {
            topic: topic.to_string(),
            type_name: type_name.to_string(),
            payload,
            times,
        };
        match sender.try_send(command) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.shared.queued_bytes.fetch_sub(len, Ordering::Relaxed);
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Serializes a message mirror to CDR on the caller's thread (microseconds) and
    /// queues it (see [`Self::record_cdr`]).
    pub fn record<T: serde::Serialize>(
        &self,
        topic: &str,
        type_name: &str,
        message: &T,
        times: MessageTimes,
    ) -> bool {
        match centroidal_msgs::cdr::try_to_cdr(message) {
            Ok(payload) => self.record_cdr(topic, type_name, payload, times),
            Err(_) => {
                self.shared.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    /// Records new parameter values (all of them), in force from log time `since` (ns).
    /// Returns false if the queue is full (then the change is not recorded).
    pub fn update_parameters(&self, parameters: BTreeMap<String, String>, since: u64) -> bool {
        self.sender
            .as_ref()
            .is_some_and(|s| s.try_send(Command::Parameters(parameters, since)).is_ok())
    }

    /// The QoS of `topic`'s writers, for its channel (send it before the topic's first
    /// message). Returns false if the queue is full (then the channel has none).
    pub fn offer_qos(&self, topic: &str, profiles: Vec<OfferedQos>) -> bool {
        self.sender.as_ref().is_some_and(|s| {
            s.try_send(Command::TopicQos(topic.to_string(), profiles))
                .is_ok()
        })
    }

    /// Asks the thread to close the open chunk now; returns at once.
    pub fn flush(&self) -> bool {
        self.sender
            .as_ref()
            .is_some_and(|s| s.try_send(Command::Flush(None)).is_ok())
    }

    /// Closes the open chunk and waits (at most `timeout`) until everything queued
    /// before is in the file. Blocks: for tests and shutdown, not for publish paths.
    pub fn flush_and_wait(&self, timeout: Duration) -> bool {
        let Some(sender) = &self.sender else {
            return false;
        };
        let (ack, done) = mpsc::channel();
        let deadline = Instant::now() + timeout;
        let mut command = Command::Flush(Some(ack));
        loop {
            match sender.try_send(command) {
                Ok(()) => break,
                Err(TrySendError::Full(c)) if Instant::now() < deadline => {
                    command = c;
                    std::thread::sleep(Duration::from_millis(1));
                }
                Err(_) => return false,
            }
        }
        done.recv_timeout(deadline.saturating_duration_since(Instant::now()))
            .is_ok()
    }

    pub fn status(&self) -> RecorderStatus {
        let mut status = self.shared.lock().clone();
        status.written = self.shared.written.load(Ordering::Relaxed);
        status.dropped = self.shared.dropped.load(Ordering::Relaxed);
        status
    }

    /// Writes what is queued, finishes the file and stops the thread.
    pub fn close(mut self) -> RecorderStatus {
        self.stop();
        self.status()
    }

    fn stop(&mut self) {
        // Dropping the sender ends the thread's loop once the queue is drained.
        self.sender = None;
        if let Some(thread) = self.thread.take() {
            if thread.join().is_err() {
                self.shared.fail(&RecordError::Io {
                    path: PathBuf::new(),
                    message: "the recorder thread panicked".into(),
                });
            }
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.stop();
    }
}

fn recorder_thread(
    options: RecorderOptions,
    receiver: mpsc::Receiver<Command>,
    shared: Arc<Shared>,
) {
    let mut bag = match BagWriter::create(options.bag.clone()) {
        Ok(bag) => Some(bag),
        Err(e) => {
            shared.fail(&e);
            None
        }
    };
    if let Some(b) = &bag {
        shared.lock().files = b.files().to_vec();
    }
    let mut flush_due: Option<Instant> = None;
    let mut reported_drops = 0;
    loop {
        let command = match flush_due {
            Some(due) => match receiver.recv_timeout(due.saturating_duration_since(Instant::now()))
            {
                Ok(c) => Some(c),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => break,
            },
            None => match receiver.recv() {
                Ok(c) => Some(c),
                Err(_) => break,
            },
        };
        let result = match command {
            None | Some(Command::Flush(None)) => {
                flush_due = None;
                bag.as_mut().map_or(Ok(()), BagWriter::flush)
            }
            Some(Command::Flush(Some(ack))) => {
                flush_due = None;
                let r = bag.as_mut().map_or(Ok(()), BagWriter::flush);
                let _ = ack.send(());
                r
            }
            Some(Command::Parameters(parameters, since)) => bag
                .as_mut()
                .map_or(Ok(()), |b| b.write_parameters(parameters, since)),
            Some(Command::TopicQos(topic, profiles)) => {
                if let Some(b) = bag.as_mut() {
                    b.set_topic_qos(&topic, profiles);
                }
                Ok(())
            }
            Some(Command::Message {
                topic,
                type_name,
                payload,
                times,
            }) => {
                shared
                    .queued_bytes
                    .fetch_sub(payload.len(), Ordering::Relaxed);
                match bag.as_mut() {
                    Some(b) => {
                        let files_before = b.files().len();
                        let r = b.write(&topic, &type_name, &payload, times);
                        if r.is_ok() {
                            shared.written.fetch_add(1, Ordering::Relaxed);
                            flush_due
                                .get_or_insert_with(|| Instant::now() + options.flush_interval);
                        } else {
                            shared.dropped.fetch_add(1, Ordering::Relaxed);
                        }
                        if b.files().len() != files_before {
                            shared.lock().files = b.files().to_vec();
                        }
                        r
                    }
                    None => {
                        shared.dropped.fetch_add(1, Ordering::Relaxed);
                        Ok(())
                    }
                }
            }
        };
        if let Err(e) = result {
            shared.fail(&e);
            // The failed writer is dropped: its Drop tries to finish the file, which
            // fails at once on the same error; nothing more is written.
            bag = None;
            flush_due = None;
        }
        // Overflow (the caller's thread only counts it) is reported from here, so the
        // callback never runs on the node's publish path.
        if !shared.failed.load(Ordering::Relaxed) {
            let dropped = shared.dropped.load(Ordering::Relaxed);
            if dropped > reported_drops {
                if let Some(callback) = &shared.on_error {
                    callback(&format!(
                        "recorder dropped {} message(s): queue full or unknown type",
                        dropped - reported_drops
                    ));
                }
                reported_drops = dropped;
            }
        }
    }
    if let Some(b) = bag {
        match b.finish() {
            Ok(files) => shared.lock().files = files,
            Err(e) => shared.fail(&e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbered_files_are_named_like_rosbag2() {
        let n = FileNaming::Numbered(PathBuf::from("/tmp/x/session.mcap"));
        assert_eq!(n.path(0), PathBuf::from("/tmp/x/session_0.mcap"));
        let n = FileNaming::Numbered(PathBuf::from("bags/run"));
        assert_eq!(n.path(3), PathBuf::from("bags/run_3.mcap"));
        let s = FileNaming::Single(PathBuf::from("a.mcap"));
        assert_eq!(s.path(5), PathBuf::from("a.mcap"));
    }

    #[test]
    fn rosbag2_yaml_parses() {
        let dir = std::env::temp_dir().join(format!("centroidal-rosbag2-{}", std::process::id()));
        let mut bag =
            BagWriter::create(BagOptions::new(FileNaming::Single(dir.join("a.mcap")))).unwrap();
        bag.write(
            "/centroidal/state",
            schema::CENTROIDAL_STATE,
            &centroidal_msgs::cdr::to_cdr(&centroidal_msgs::messages::CentroidalState::default()),
            MessageTimes {
                log_time: 5,
                publish_time: 4,
            },
        )
        .unwrap();
        let file = bag.current.as_ref().unwrap();
        let record = rosbag2_metadata(file, &bag.options);
        let yaml = &record.metadata[ROSBAG2_METADATA_KEY];
        let v = bag_metadata::BagMetadata::from_yaml(yaml).unwrap();
        assert_eq!(v.version, 8);
        assert_eq!(v.storage_identifier, "mcap");
        assert_eq!(v.message_count, 1);
        assert_eq!(v.starting_time.nanoseconds_since_epoch, 5);
        assert_eq!(v.duration.nanoseconds, 0);
        let topic = &v.topics_with_message_count[0];
        assert_eq!(topic.topic_metadata.name, "/centroidal/state");
        assert_eq!(topic.topic_metadata.type_name, schema::CENTROIDAL_STATE);
        assert_eq!(topic.topic_metadata.serialization_format, "cdr");
        assert_eq!(topic.message_count, 1);
        assert_eq!(v.relative_file_paths, ["a.mcap"]);
        assert_eq!(v.files[0].path, "a.mcap");
        assert_eq!(v.files[0].message_count, 1);
        bag.finish().unwrap();
        let _ = std::fs::remove_dir_all(dir);
    }
}
