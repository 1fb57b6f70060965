//! `centroidal recover IN OUT`: rewrites a file whose writer was killed (no summary, no
//! footer, a dangling placeholder chunk; docs/recordings.md, "Killed writers") into a
//! valid one. Every message of the closed chunks is kept, with the schemas, channels
//! (same ids), metadata records and attachments, in file order; only the unfinished
//! tail is lost. A complete file comes out equivalent (re-chunked, with a fresh summary).

use super::scan::{self, Event, ScanReport};
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// What was recovered.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RecoverReport {
    pub scan: ScanReport,
    pub schemas: u64,
    pub channels: u64,
    pub messages: u64,
    pub metadata: u64,
    pub attachments: u64,
}

/// Recovers `input` into `output` (which must be another file).
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport, String> {
    let same = match (input.canonicalize(), output.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if same {
        return Err(format!(
            "{}: the output must be another file than the input",
            output.display()
        ));
    }
    let out_name = output.display().to_string();
    let sink = File::create(output).map_err(|e| format!("cannot create {out_name}: {e}"))?;
    let mut writer: Option<mcap::Writer<BufWriter<File>>> = None;
    let mut pending_sink = Some(BufWriter::new(sink));
    let mut report = RecoverReport::default();
    // The writer is created at the Header record (to keep its profile and library);
    // a file without one gets the ros2 profile.
    let make_writer = |sink: BufWriter<File>, profile: &str, library: &str| {
        WriteOptions::new()
            .profile(profile)
            .library(library)
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .create(sink)
            .map_err(|e| format!("cannot write {out_name}: {e}"))
    };
    let scan_report = scan::scan(input, |event| {
        if let Event::Header(h) = &event {
            if let Some(sink) = pending_sink.take() {
                writer = Some(make_writer(sink, &h.profile, &h.library)?);
            }
            return Ok(());
        }
        if writer.is_none() {
            if let Some(sink) = pending_sink.take() {
                writer = Some(make_writer(sink, super::writer::PROFILE, "")?);
            }
        }
        let w = writer.as_mut().expect("created above");
        let fail = |e: mcap::McapError| format!("cannot write {out_name}: {e}");
        match event {
            Event::Header(_) => unreachable!("handled above"),
            Event::Schema(s) => {
                w.add_schema_with_id(s.id, &s.name, &s.encoding, &s.data)
                    .map_err(fail)?;
                report.schemas += 1;
            }
            Event::Channel(c) => {
                let schema_id = c.schema.as_ref().map_or(0, |s| s.id);
                w.add_channel_with_id(c.id, schema_id, &c.topic, &c.message_encoding, &c.metadata)
                    .map_err(fail)?;
                report.channels += 1;
            }
            Event::Message(m) => {
                let header = MessageHeader {
                    channel_id: m.channel.id,
                    sequence: m.sequence,
                    log_time: m.log_time,
                    publish_time: m.publish_time,
                };
                w.write_to_known_channel(&header, &m.data).map_err(fail)?;
                report.messages += 1;
            }
            Event::Metadata(m) => {
                w.write_metadata(&m).map_err(fail)?;
                report.metadata += 1;
            }
            Event::Attachment(a) => {
                w.attach(&a).map_err(fail)?;
                report.attachments += 1;
            }
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    let mut writer = match writer {
        Some(w) => w,
        None => make_writer(
            pending_sink
                .take()
                .expect("no writer, so the sink is unused"),
            super::writer::PROFILE,
            "",
        )?,
    };
    writer
        .finish()
        .map_err(|e| format!("cannot write {out_name}: {e}"))?;
    report.scan = scan_report;
    Ok(report)
}
