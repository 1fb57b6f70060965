//! `centroidal replay --realtime`: republishes a recording's inputs (every ContactPlan
//! and CentroidalState, recognised by schema name) on DDS for a running node, at their
//! recorded pace (by log time), on the topics they were recorded on (after
//! `--remap`), with the node's QoS: plans reliable and transient local, states
//! reliable and volatile (as the demo and tests send them).
//!
//! Before the first message it waits until every topic has a subscriber, and a little
//! longer: a writer can see the node's reader before that reader sees the writer, and
//! a volatile state sent in between is lost. After the last message it waits again,
//! so that reliable samples are delivered before the participant leaves.

use super::client::Discovery;
use super::{message_type, qos, remapped, split_topic_name, Remap};
use centroidal_msgs::{cdr, messages as msg};
use centroidal_record::scan::{self, Event};
use centroidal_record::{schema, writer};
use ros2_client::{Context, Name, Node, NodeName, NodeOptions, Publisher};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// How the replay talks to the node.
#[derive(Debug, Clone)]
pub struct RealtimeOptions {
    pub domain_id: u16,
    /// Applied to the recorded topic names.
    pub remaps: Vec<Remap>,
    /// Longest wait for the node's subscriptions to be discovered.
    pub match_timeout: Duration,
    /// Wait after discovery, so that the node's readers have matched the writers too
    /// (the node's best-effort state reader sends nothing that would tell).
    pub settle: Duration,
    /// Wait after the last message before leaving.
    pub linger: Duration,
    /// `--enclave` (SROS2), used with `ROS_SECURITY_ENABLE=true` ([`crate::security`]).
    pub enclave: Option<String>,
}

impl Default for RealtimeOptions {
    fn default() -> Self {
        RealtimeOptions {
            domain_id: 0,
            remaps: Vec::new(),
            match_timeout: Duration::from_secs(20),
            settle: Duration::from_millis(500),
            linger: Duration::from_millis(500),
            enclave: None,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct RealtimeReport {
    pub plans: usize,
    pub states: usize,
    /// Log time from the first to the last published input.
    pub recorded_span: Duration,
    /// Wall time from the first to the last publication.
    pub replayed_span: Duration,
    /// Most a publication came after its recorded time (relative to the first).
    pub max_lateness: Duration,
    /// The topics published on, after remapping.
    pub topics: Vec<String>,
    /// A truncated input, messages that did not decode.
    pub notes: Vec<String>,
}

enum Payload {
    Plan(msg::ContactPlan),
    State(msg::CentroidalState),
}

struct Input {
    log_time: u64,
    topic: String,
    payload: Payload,
}

/// Reads the inputs of `path` in log order (equal times keep file order).
fn read_inputs(path: &Path, notes: &mut Vec<String>) -> Result<Vec<Input>, String> {
    let mut inputs = Vec::new();
    let mut undecodable = 0usize;
    let report = scan::scan(path, |event| {
        let Event::Message(m) = event else {
            return Ok(());
        };
        let Some(schema) = &m.channel.schema else {
            return Ok(());
        };
        if m.channel.message_encoding != writer::MESSAGE_ENCODING {
            return Ok(());
        }
        let payload = match schema.name.as_str() {
            schema::CONTACT_PLAN => cdr::from_cdr(&m.data).map(Payload::Plan),
            schema::CENTROIDAL_STATE => cdr::from_cdr(&m.data).map(Payload::State),
            _ => return Ok(()),
        };
        match payload {
            Ok(payload) => inputs.push(Input {
                log_time: m.log_time,
                topic: m.channel.topic.clone(),
                payload,
            }),
            Err(_) => undecodable += 1,
        }
        Ok(())
    })
    .map_err(|e| e.to_string())?;
    if let Some(reason) = report.stopped {
        notes.push(format!(
            "{}: read up to byte {} only: {reason}",
            path.display(),
            report.valid_bytes
        ));
    }
    if undecodable > 0 {
        notes.push(format!(
            "{undecodable} input message(s) did not decode and were skipped"
        ));
    }
    inputs.sort_by_key(|i| i.log_time);
    Ok(inputs)
}

/// The writers, one per (remapped) topic and type.
#[derive(Default)]
struct Writers {
    plans: BTreeMap<String, Publisher<msg::ContactPlan>>,
    states: BTreeMap<String, Publisher<msg::CentroidalState>>,
}

fn ros_name(full: &str) -> Result<Name, String> {
    let (namespace, base) = split_topic_name(full)?;
    Name::new(&namespace, &base).map_err(|e| format!("topic {full}: {e:?}"))
}

fn create_writers(node: &mut Node, inputs: &[Input], remaps: &[Remap]) -> Result<Writers, String> {
    let dds = |e: ros2_client::CreateError| format!("replay: {e:?}");
    let mut writers = Writers::default();
    for input in inputs {
        let topic = remapped(&input.topic, remaps);
        match input.payload {
            Payload::Plan(_) if !writers.plans.contains_key(&topic) => {
                let t = node
                    .create_topic(
                        &ros_name(&topic)?,
                        message_type::<msg::ContactPlan>(),
                        &qos::latched(),
                    )
                    .map_err(dds)?;
                writers
                    .plans
                    .insert(topic, node.create_publisher(&t, None).map_err(dds)?);
            }
            Payload::State(_) if !writers.states.contains_key(&topic) => {
                let t = node
                    .create_topic(
                        &ros_name(&topic)?,
                        message_type::<msg::CentroidalState>(),
                        &qos::state_writer(),
                    )
                    .map_err(dds)?;
                writers
                    .states
                    .insert(topic, node.create_publisher(&t, None).map_err(dds)?);
            }
            _ => {}
        }
    }
    Ok(writers)
}

/// Republishes the inputs of `input` (see the module documentation). `progress` gets
/// one line per stage (discovery, start, end).
pub fn replay_realtime(
    input: &Path,
    options: &RealtimeOptions,
    progress: &mut dyn FnMut(&str),
) -> Result<RealtimeReport, String> {
    let mut report = RealtimeReport::default();
    let inputs = read_inputs(input, &mut report.notes)?;
    let (Some(first), Some(last)) = (inputs.first(), inputs.last()) else {
        return Err(format!(
            "{}: no {} or {} messages to replay",
            input.display(),
            schema::CONTACT_PLAN,
            schema::CENTROIDAL_STATE
        ));
    };
    let (first_log_time, last_log_time) = (first.log_time, last.log_time);

    let (context_options, _security) = crate::security::context_options_from_env(
        options.domain_id,
        options.enclave.as_deref(),
        &crate::Logger::stderr_only(),
    )?;
    let context = Context::with_options(context_options)
        .map_err(|e| format!("cannot create the DDS participant: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", "centroidal_replay").map_err(|e| format!("{e:?}"))?,
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| format!("cannot create the replay node: {e:?}"))?;
    let writers = create_writers(&mut node, &inputs, &options.remaps)?;
    report.topics = writers
        .plans
        .keys()
        .chain(writers.states.keys())
        .cloned()
        .collect();
    // The spinner tracks matched readers (get_subscription_count) and the node's
    // discovery events wake the match wait, as the planner client's do.
    let discovery = Discovery::start(&mut node).map_err(|e| format!("replay: {e}"))?;

    progress(&format!(
        "waiting for subscribers on {} (ROS domain {})",
        report.topics.join(", "),
        options.domain_id
    ));
    let unmatched = |node: &Node| -> Option<String> {
        let plans = writers
            .plans
            .iter()
            .find(|(_, w)| w.get_subscription_count(node) == 0);
        let states = writers
            .states
            .iter()
            .find(|(_, w)| w.get_subscription_count(node) == 0);
        plans
            .map(|(t, _)| t.clone())
            .or_else(|| states.map(|(t, _)| t.clone()))
    };
    if discovery
        .wait_for(options.match_timeout, "subscribers", || {
            unmatched(&node).is_none()
        })
        .is_err()
    {
        return Err(format!(
            "no subscriber on {} within {:?}: is `centroidal node` running on ROS domain {}?",
            unmatched(&node).unwrap_or_default(),
            options.match_timeout,
            options.domain_id
        ));
    }
    // Not an event: the node's state reader is best effort, so nothing (no ACKNACK)
    // tells this writer that the node's reader has matched it in turn.
    std::thread::sleep(options.settle);

    progress(&format!(
        "replaying {} messages over {:.3} s",
        inputs.len(),
        (last_log_time - first_log_time) as f64 * 1e-9
    ));
    let origin = Instant::now();
    let mut last_sent = origin;
    for item in &inputs {
        let due = origin + Duration::from_nanos(item.log_time - first_log_time);
        let now = Instant::now();
        if due > now {
            std::thread::sleep(due - now);
        }
        let sent = Instant::now();
        report.max_lateness = report.max_lateness.max(sent.saturating_duration_since(due));
        let topic = remapped(&item.topic, &options.remaps);
        match &item.payload {
            Payload::Plan(plan) => {
                writers.plans[&topic]
                    .publish(plan.clone())
                    .map_err(|e| format!("cannot publish a plan on {topic}: {e:?}"))?;
                report.plans += 1;
            }
            Payload::State(state) => {
                writers.states[&topic]
                    .publish(state.clone())
                    .map_err(|e| format!("cannot publish a state on {topic}: {e:?}"))?;
                report.states += 1;
            }
        }
        last_sent = sent;
    }
    report.replayed_span = last_sent.duration_since(origin);
    report.recorded_span = Duration::from_nanos(last_log_time - first_log_time);
    std::thread::sleep(options.linger);
    drop(writers);
    drop(node);
    discovery.join();
    Ok(report)
}
