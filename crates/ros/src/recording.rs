//! The node's recording: the `record_path`, `record_max_bytes` and
//! `record_max_seconds` parameters turned into a [`Recorder`] that the main loop (what
//! it receives), the solver thread (what it publishes) and the parameter callback (what
//! changes) all write to.
//!
//! Recording never blocks planning: [`Recorder::record`] only queues, and a replaced
//! file is closed (summary, footer) by one closing thread behind a queue of
//! [`CLOSING_QUEUE`] files, so a peer switching `record_path` in a loop costs neither
//! threads nor memory without bound (past the queue the main loop closes the file
//! itself, which slows only the switching). Only [`Recording::close`], at shutdown,
//! waits for the files to be finished.
//!
//! Each channel carries the QoS its writers offered (`offered_qos_profiles`): the
//! node's own QoS for what it publishes, the remote writers' as discovery reported them
//! for what it receives (given with the topic's first message to each recorder).

use super::params::NodeSettings;
use super::Logger;
use centroidal_record::qos::OfferedQos;
use centroidal_record::{BagOptions, FileNaming, MessageTimes, Recorder, RecorderOptions};
use std::collections::BTreeSet;
use std::path::PathBuf;
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::sync::{Mutex, RwLock};
use std::thread::JoinHandle;

/// Replaced files waiting for the closing thread.
pub const CLOSING_QUEUE: usize = 4;

/// The recorder now in use, and the path it was opened for.
struct Active {
    path: String,
    recorder: Recorder,
    /// Received topics whose writers' QoS this recorder has been given.
    qos_given: Mutex<BTreeSet<String>>,
}

/// Shared by the node's threads (see the module documentation).
pub struct Recording {
    active: RwLock<Option<Active>>,
    /// The closing thread and its queue; taken at shutdown.
    closer: Mutex<Option<(SyncSender<Active>, JoinHandle<()>)>>,
    /// Replaced once the node (and its /rosout) exists; see [`Self::set_logger`].
    log: Mutex<Logger>,
    /// The topics the node publishes, recorded with [`OfferedQos::latched`].
    published: Vec<String>,
    /// The ROS distribution of the build (`ros_distro` of the files).
    ros_distro: String,
    /// `dds_security` of the files (the enclave, under SROS2); empty when off.
    dds_security: String,
}

/// How files are named for `record_path` (see [`NodeSettings::record_path`]): exactly
/// that file, or numbered files when a split limit is set.
pub fn file_naming(settings: &NodeSettings) -> FileNaming {
    let path = PathBuf::from(&settings.record_path);
    if settings.record_max_bytes > 0 || settings.record_max_seconds > 0.0 {
        FileNaming::Numbered(path)
    } else {
        FileNaming::Single(path)
    }
}

impl Recording {
    /// `published`: the full names of the topics the node publishes (all latched).
    pub fn new(log: Logger, published: Vec<String>) -> Recording {
        Recording {
            active: RwLock::new(None),
            closer: Mutex::new(None),
            log: Mutex::new(log),
            published,
            ros_distro: super::ROS_DISTRO.to_string(),
            dds_security: String::new(),
        }
    }

    /// Says in every file's metadata that the session ran under DDS-Security (the
    /// enclave and subject; no keys or certificates).
    pub fn with_dds_security(mut self, text: String) -> Recording {
        self.dds_security = text;
        self
    }

    /// Where the recording's messages are logged from now on.
    pub fn set_logger(&self, log: Logger) {
        *self.log.lock().unwrap_or_else(|p| p.into_inner()) = log;
    }

    fn log(&self) -> Logger {
        self.log.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    fn read(&self) -> std::sync::RwLockReadGuard<'_, Option<Active>> {
        // A panic while holding the lock leaves a usable recorder (or none) behind.
        self.active.read().unwrap_or_else(|p| p.into_inner())
    }

    fn write(&self) -> std::sync::RwLockWriteGuard<'_, Option<Active>> {
        self.active.write().unwrap_or_else(|p| p.into_inner())
    }

    /// Follows `record_path`: opens a recorder when it becomes non-empty, replaces the
    /// recorder when it changes (the old file is finished in the background), stops
    /// when it becomes empty. The split limits apply to the files opened from then on.
    /// Cheap when nothing changed (one string comparison); called on every loop turn.
    pub fn follow(&self, settings: &NodeSettings) {
        let unchanged = match self.read().as_ref() {
            Some(active) => active.path == settings.record_path,
            None => settings.record_path.is_empty(),
        };
        if unchanged {
            return;
        }
        let replacement = if settings.record_path.is_empty() {
            None
        } else {
            self.start(settings)
        };
        let old = std::mem::replace(&mut *self.write(), replacement);
        if let Some(old) = old {
            self.close_in_background(old);
        }
    }

    fn lock_closer(
        &self,
    ) -> std::sync::MutexGuard<'_, Option<(SyncSender<Active>, JoinHandle<()>)>> {
        self.closer.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Hands a replaced recorder to the closing thread (started on first use); when its
    /// queue is full, or no thread can be started, finishes it here.
    fn close_in_background(&self, old: Active) {
        let mut closer = self.lock_closer();
        if closer.is_none() {
            let (sender, queue) = mpsc::sync_channel::<Active>(CLOSING_QUEUE);
            let log = self.log();
            match std::thread::Builder::new()
                .name("recorder-close".into())
                .spawn(move || {
                    for active in queue {
                        finish(active, &log);
                    }
                }) {
                Ok(handle) => *closer = Some((sender, handle)),
                Err(e) => {
                    drop(closer);
                    self.log().warn(&format!(
                        "cannot start a thread to close recordings ({e}); closing it on the main loop"
                    ));
                    finish(old, &self.log());
                    return;
                }
            }
        }
        let sender = &closer.as_ref().expect("started above").0;
        match sender.try_send(old) {
            Ok(()) => {}
            Err(TrySendError::Full(old)) | Err(TrySendError::Disconnected(old)) => {
                drop(closer);
                self.log().warn(&format!(
                    "{CLOSING_QUEUE} recordings are already waiting to be closed; closing {:?} on the main loop",
                    old.path
                ));
                finish(old, &self.log());
            }
        }
    }

    fn start(&self, settings: &NodeSettings) -> Option<Active> {
        let naming = file_naming(settings);
        let mut bag = BagOptions::new(naming.clone());
        bag.max_bytes = settings.record_max_bytes;
        bag.max_seconds = settings.record_max_seconds;
        bag.parameters = settings.parameter_texts();
        bag.ros_distro = self.ros_distro.clone();
        bag.dds_security = self.dds_security.clone();
        for topic in &self.published {
            bag.topic_qos
                .insert(topic.clone(), vec![OfferedQos::latched()]);
        }
        let log = self.log();
        // Called on the recorder thread, once for an I/O error (recording stops) and
        // once per overflow episode (messages dropped, recording goes on).
        let on_error = Box::new(move |e: &str| {
            if e.starts_with("recording stopped") {
                log.error(e)
            } else {
                log.warn(e)
            }
        });
        match Recorder::start(RecorderOptions::new(bag), Some(on_error)) {
            Ok(recorder) => {
                self.log().info(&match &naming {
                    FileNaming::Single(p) => format!("recording to {}", p.display()),
                    FileNaming::Numbered(p) => format!(
                        "recording to {}_N.mcap (new file every {} bytes / {} s)",
                        p.with_extension("").display(),
                        settings.record_max_bytes,
                        settings.record_max_seconds
                    ),
                });
                Some(Active {
                    path: settings.record_path.clone(),
                    recorder,
                    qos_given: Mutex::new(BTreeSet::new()),
                })
            }
            Err(e) => {
                self.log().error(&format!(
                    "recording stopped: cannot start the recorder: {e}"
                ));
                None
            }
        }
    }

    /// Queues a message for the file (nothing when not recording); returns at once.
    pub fn record<T: serde::Serialize>(
        &self,
        topic: &str,
        type_name: &str,
        message: &T,
        times: MessageTimes,
    ) {
        if let Some(active) = self.read().as_ref() {
            active.recorder.record(topic, type_name, message, times);
        }
    }

    /// Queues a received message as it came off the wire (`payload`: the full CDR
    /// payload). With the topic's first message to this recorder, its writers' QoS
    /// (`offered`, asked only then) goes to the channel.
    pub fn record_received(
        &self,
        topic: &str,
        type_name: &str,
        payload: Vec<u8>,
        times: MessageTimes,
        offered: impl FnOnce() -> Vec<OfferedQos>,
    ) {
        if let Some(active) = self.read().as_ref() {
            let first = active
                .qos_given
                .lock()
                .unwrap_or_else(|p| p.into_inner())
                .insert(topic.to_string());
            if first {
                active.recorder.offer_qos(topic, offered());
            }
            active.recorder.record_cdr(topic, type_name, payload, times);
        }
    }

    /// Records the parameters now in force (all of them).
    pub fn parameters_changed(&self, settings: &NodeSettings) {
        if let Some(active) = self.read().as_ref() {
            if !active.recorder.update_parameters(
                settings.parameter_texts(),
                centroidal_record::writer::unix_time_ns(),
            ) {
                self.log()
                    .warn("the recorder's queue is full: this parameter change is not recorded");
            }
        }
    }

    /// Why recording stopped, if it did (full disk, unwritable path).
    pub fn error(&self) -> Option<String> {
        self.read().as_ref().and_then(|a| a.recorder.status().error)
    }

    /// Finishes every file (blocks until they have their summary and footer): the
    /// node's last act at shutdown, after the solver thread has published its last.
    pub fn close(&self) {
        let active = self.write().take();
        if let Some(active) = active {
            finish(active, &self.log());
        }
        // Dropping the queue ends the closing thread once it has finished the rest.
        let closer = self.lock_closer().take();
        if let Some((queue, handle)) = closer {
            drop(queue);
            let _ = handle.join();
        }
    }
}

fn finish(active: Active, log: &Logger) {
    let status = active.recorder.close();
    let files: Vec<String> = status
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    let dropped = if status.dropped > 0 {
        format!(", {} not recorded", status.dropped)
    } else {
        String::new()
    };
    match &status.error {
        None => log.info(&format!(
            "recording closed: {} messages in {}{dropped}",
            status.written,
            files.join(", ")
        )),
        Some(e) => log.warn(&format!(
            "recording of {:?} ended with an error: {e} ({} messages written{dropped})",
            active.path, status.written
        )),
    }
}

/// The `message` of a trajectory published while recording is stopped by an error.
pub fn with_recording_error(message: &str, error: &str) -> String {
    if message.is_empty() {
        error.to_string()
    } else {
        format!("{message}; {error}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_are_numbered_only_when_split() {
        let mut s = NodeSettings {
            record_path: "/tmp/x/session.mcap".into(),
            ..Default::default()
        };
        assert_eq!(
            file_naming(&s),
            FileNaming::Single("/tmp/x/session.mcap".into())
        );
        s.record_max_seconds = 10.0;
        assert_eq!(
            file_naming(&s),
            FileNaming::Numbered("/tmp/x/session.mcap".into())
        );
        assert_eq!(
            with_recording_error("", "recording stopped: x"),
            "recording stopped: x"
        );
        assert_eq!(
            with_recording_error("converged", "recording stopped: x"),
            "converged; recording stopped: x"
        );
    }

    #[test]
    fn following_record_path_opens_switches_and_stops() {
        let dir = std::env::temp_dir().join(format!("centroidal-follow-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let recording = Recording::new(Logger::stderr_only(), Vec::new());
        let mut s = NodeSettings::default();
        recording.follow(&s);
        assert!(recording.read().is_none());
        let state = centroidal_msgs::messages::CentroidalState::default();
        let times = MessageTimes {
            log_time: 10,
            publish_time: 9,
        };
        for name in ["a.mcap", "b.mcap"] {
            s.record_path = dir.join(name).display().to_string();
            recording.follow(&s);
            recording.record(
                centroidal_record::STATE_TOPIC,
                centroidal_record::schema::CENTROIDAL_STATE,
                &state,
                times,
            );
        }
        s.record_path.clear();
        recording.follow(&s);
        assert!(recording.read().is_none());
        recording.close();
        for name in ["a.mcap", "b.mcap"] {
            let bytes = std::fs::read(dir.join(name)).unwrap();
            let summary = mcap::Summary::read(&bytes).unwrap().expect("finished");
            assert_eq!(summary.stats.unwrap().message_count, 1, "{name}");
        }
        assert_eq!(recording.error(), None);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
