//! The DDS side of the node: one ros2-client participant with the topics of
//! docs/topics.md, the parameter services (through the spinner), and a main loop that
//! hands work to the solver thread so that DDS keeps being serviced during a solve.
//! What is solved when is `centroidal_session` (time, scheduler, job), shared with replay.
//!
//! Threads: the main loop (this module, `mio` polling the subscriptions and a waker),
//! the spinner (parameter services, graph bookkeeping), the solver (which owns the
//! trajectory publisher), the recorder's (see [`super::recording`]), and RustDDS's own.
//!
//! Nothing a peer sends queues without bound: the input topics keep at most
//! [`wire::MAX_CACHED_SAMPLES`] samples in the DDS cache, each wake-up takes at most
//! [`MAX_TAKES_PER_WAKE`] per topic, states overwrite each other in the scheduler, the
//! solver's mailbox holds one job and one INVALID_PLAN answer (a newer answer replaces
//! an unpublished one, counted in the log), and warnings a peer can trigger at any rate
//! are logged once a second with a count ([`Throttle`]).

use super::capture_region::CaptureRegionPublisher;
use super::clock::{Clock, NodeClock};
use super::graph::{self, Topic};
use super::params::NodeSettings;
use super::recording::{self, Recording};
use super::visualization::{self, MarkerArray, Path};
use super::wire::{self, WireBytes};
use super::{remapped, split_topic_name, Logger, Remap, NODE_NAME};
use centroidal_core::model;
use centroidal_core::solve::StopSignal;
use centroidal_msgs::messages as msg;
use centroidal_record::qos::{self as record_qos, OfferedQos};
use centroidal_record::{schema, MessageTimes};
use centroidal_session::job::{self, SolveJob};
use centroidal_session::scheduler::{Scheduler, StateVerdict};
use centroidal_session::time::{ActivePlan, StampedState};
use centroidal_session::Throttle;
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token, Waker};
use ros2_client::dds::rustdds::{self, policy};
use ros2_client::{Context, Name, Node, NodeName, NodeOptions, Publisher, Subscription};
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

const PLAN_READY: Token = Token(0);
const STATE_READY: Token = Token(1);
const WOKEN: Token = Token(2);
const CLOCK_READY: Token = Token(3);

/// Most samples taken from one subscription per wake-up, so a flooding peer cannot
/// starve the rest of the loop (the remainder is taken on the next round).
pub const MAX_TAKES_PER_WAKE: usize = 64;

/// Seconds between two log lines of the same kind of peer-triggered warning.
const WARN_INTERVAL: f64 = 1.0;

/// How the node is started.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// ROS namespace of the node (its parameter services live under it); "/" = root.
    pub namespace: String,
    pub domain_id: u16,
    /// Initial parameter values (defaults, then a parameters file).
    pub settings: NodeSettings,
    /// Topic remappings (`--remap FROM:=TO`), applied to the default names.
    pub remaps: Vec<Remap>,
    /// `--enclave` (SROS2): the enclave in `ROS_SECURITY_KEYSTORE`, used when
    /// `ROS_SECURITY_ENABLE=true` (see [`crate::security`]).
    pub enclave: Option<String>,
}

impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            namespace: "/".into(),
            domain_id: 0,
            settings: NodeSettings::default(),
            remaps: Vec::new(),
            enclave: None,
        }
    }
}

/// Asks a running node to stop (from a signal thread, another thread of the demo).
#[derive(Clone)]
pub struct ShutdownHandle {
    requested: Arc<AtomicBool>,
    waker: Arc<Waker>,
}

impl ShutdownHandle {
    pub fn request(&self) {
        self.requested.store(true, Ordering::SeqCst);
        // A failed wake only delays the stop to the next DDS event.
        let _ = self.waker.wake();
    }

    fn is_requested(&self) -> bool {
        self.requested.load(Ordering::SeqCst)
    }
}

/// What the main loop hands the solver thread: at most one of each, never a queue.
#[derive(Default)]
struct Mailbox {
    /// Posted only while the solver is idle, so it never replaces another.
    job: Option<Box<SolveJob>>,
    /// An INVALID_PLAN answer (a trajectory with no plan behind it), published with an
    /// empty path and markers that clear the view. A newer one replaces it: the topic
    /// is latched with depth 1, so only the newest would stay visible anyway.
    answer: Option<Box<msg::CentroidalTrajectory>>,
    /// Answers replaced before they were published, not yet logged.
    replaced_answers: u64,
    closed: bool,
}

enum Request {
    Solve(Box<SolveJob>),
    Publish(Box<msg::CentroidalTrajectory>, u64),
}

#[derive(Default)]
struct SolverMailbox {
    inner: Mutex<Mailbox>,
    ready: Condvar,
}

impl SolverMailbox {
    fn lock(&self) -> std::sync::MutexGuard<'_, Mailbox> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn post_job(&self, job: SolveJob) {
        self.lock().job = Some(Box::new(job));
        self.ready.notify_one();
    }

    fn post_answer(&self, answer: msg::CentroidalTrajectory) {
        let mut mailbox = self.lock();
        if mailbox.answer.replace(Box::new(answer)).is_some() {
            mailbox.replaced_answers += 1;
        }
        self.ready.notify_one();
    }

    fn close(&self) {
        self.lock().closed = true;
        self.ready.notify_one();
    }

    /// The next request (answers first: they are older than any job posted after
    /// them), or `None` once closed and empty.
    fn next(&self) -> Option<Request> {
        let mut mailbox = self.lock();
        loop {
            if let Some(answer) = mailbox.answer.take() {
                let replaced = std::mem::take(&mut mailbox.replaced_answers);
                return Some(Request::Publish(answer, replaced));
            }
            if let Some(job) = mailbox.job.take() {
                return Some(Request::Solve(job));
            }
            if mailbox.closed {
                return None;
            }
            mailbox = self.ready.wait(mailbox).unwrap_or_else(|p| p.into_inner());
        }
    }
}

/// The full (remapped) names of the node's topics, as they are recorded.
#[derive(Debug, Clone)]
struct TopicNames {
    contact_plan: String,
    state: String,
    trajectory: String,
    com_path: String,
    markers: String,
    capture_region: String,
}

impl TopicNames {
    /// The default names, then the command line's remappings.
    fn new(remaps: &[Remap]) -> TopicNames {
        let name = |default: &str| remapped(default, remaps);
        TopicNames {
            contact_plan: name(graph::CONTACT_PLAN.name),
            state: name(graph::STATE.name),
            trajectory: name(graph::TRAJECTORY.name),
            com_path: name(graph::COM_PATH.name),
            markers: name(graph::MARKERS.name),
            capture_region: name(graph::CAPTURE_REGION.name),
        }
    }

    /// What the node publishes (all latched), as the recording lists it.
    fn published(&self) -> Vec<String> {
        vec![
            self.trajectory.clone(),
            self.com_path.clone(),
            self.markers.clone(),
            self.capture_region.clone(),
        ]
    }
}

/// A full topic name as ros2-client takes it (namespace and base name).
fn ros_name(full: &str) -> Result<Name, String> {
    let (namespace, name) = split_topic_name(full)?;
    Name::new(&namespace, &name).map_err(|e| format!("topic {full}: {e:?}"))
}

fn create_error(what: &str, e: ros2_client::CreateError) -> String {
    format!("cannot create {what}: {e:?}")
}

/// The node's writer of `topic` on the full (remapped) name `full`; `what` names it in
/// the errors.
fn publisher<M: centroidal_msgs::RosMessage + serde::Serialize>(
    node: &mut Node,
    topic: &Topic<M>,
    full: &str,
    what: &str,
) -> Result<Publisher<M>, String> {
    let dds_topic = node
        .create_topic(&ros_name(full)?, topic.message_type(), &topic.qos)
        .map_err(|e| create_error(&format!("the {what} topic"), e))?;
    node.create_publisher(&dds_topic, None)
        .map_err(|e| create_error(&format!("the {what} publisher"), e))
}

/// The DDS source timestamp of a received sample in ns, as the recording's publish time.
fn source_time_ns(info: &ros2_client::MessageInfo) -> Option<u64> {
    info.source_timestamp()
        .and_then(|t| u64::try_from(t.to_nanos()).ok())
}

/// What the solver thread publishes: every trajectory, then its CoM path and markers.
struct Outputs {
    trajectory: Publisher<msg::CentroidalTrajectory>,
    com_path: Publisher<Path>,
    markers: Publisher<MarkerArray>,
    recording: Arc<Recording>,
    names: TopicNames,
}

impl Outputs {
    /// The writers of the trajectory and its visualization, latched so that rviz2
    /// started later shows the plan.
    fn create(
        node: &mut Node,
        names: &TopicNames,
        recording: Arc<Recording>,
    ) -> Result<Outputs, String> {
        Ok(Outputs {
            trajectory: publisher(node, &graph::TRAJECTORY, &names.trajectory, "trajectory")?,
            com_path: publisher(node, &graph::COM_PATH, &names.com_path, "CoM path")?,
            markers: publisher(node, &graph::MARKERS, &names.markers, "markers")?,
            recording,
            names: names.clone(),
        })
    }

    fn publish(
        &self,
        mut trajectory: msg::CentroidalTrajectory,
        plan: Option<&model::ContactPlan>,
        marker_time: f64,
        log: &Logger,
    ) {
        // Whoever uses the trajectory learns that its session is no longer recorded.
        if let Some(error) = self.recording.error() {
            trajectory.message = recording::with_recording_error(&trajectory.message, &error);
        }
        // The visualization is built first so that the trajectory can be moved into
        // the publisher; both are cheap next to a solve.
        let path = visualization::com_path(&trajectory);
        let markers = visualization::markers(&trajectory, plan, marker_time);
        let (plan_id, status) = (trajectory.plan_id.clone(), trajectory.status);
        // Recorded as sent: serialized here (microseconds), written by the recorder's
        // thread, so the publish is not delayed by the disk.
        let sent = MessageTimes::sent_now();
        self.recording.record(
            &self.names.trajectory,
            schema::CENTROIDAL_TRAJECTORY,
            &trajectory,
            sent,
        );
        self.recording
            .record(&self.names.com_path, schema::PATH, &path, sent);
        self.recording
            .record(&self.names.markers, schema::MARKER_ARRAY, &markers, sent);
        if let Err(e) = self.trajectory.publish(trajectory) {
            log.error(&format!(
                "cannot publish the trajectory of plan '{plan_id}' (status {status}): {e:?}"
            ));
        }
        if let Err(e) = self.com_path.publish(path) {
            log.warn(&format!(
                "cannot publish the CoM path of plan '{plan_id}': {e:?}"
            ));
        }
        if let Err(e) = self.markers.publish(markers) {
            log.warn(&format!(
                "cannot publish the markers of plan '{plan_id}': {e:?}"
            ));
        }
    }
}

/// The QoS the remote writers of a DDS topic offered, as discovery reported them, in
/// rosbag2's terms. DDS does not announce history, so it is "unknown" (as rosbag2
/// records remote publishers too); policies a writer left out take the DDS defaults
/// for writers (reliable, volatile, automatic liveliness, infinite durations).
fn offered_qos(context: &Context, dds_topic: &str) -> Vec<OfferedQos> {
    let duration = |d: rustdds::Duration| {
        (d != rustdds::Duration::INFINITE).then(|| d.to_nanoseconds().max(0) as u64)
    };
    context
        .domain_participant()
        .discovered_writers()
        .iter()
        .filter(|w| w.publication_topic_data.topic_name == dds_topic)
        .map(|w| {
            let q = w.publication_topic_data.qos();
            let (liveliness, lease) = match q.liveliness() {
                Some(policy::Liveliness::Automatic { lease_duration }) => {
                    (record_qos::Liveliness::Automatic, duration(lease_duration))
                }
                Some(policy::Liveliness::ManualByParticipant { lease_duration }) => (
                    record_qos::Liveliness::ManualByNode,
                    duration(lease_duration),
                ),
                Some(policy::Liveliness::ManualByTopic { lease_duration }) => (
                    record_qos::Liveliness::ManualByTopic,
                    duration(lease_duration),
                ),
                None => (record_qos::Liveliness::Automatic, None),
            };
            OfferedQos {
                history: record_qos::History::Unknown,
                reliability: match q.reliability() {
                    Some(policy::Reliability::BestEffort) => record_qos::Reliability::BestEffort,
                    _ => record_qos::Reliability::Reliable,
                },
                durability: match q.durability() {
                    Some(policy::Durability::Volatile) | None => record_qos::Durability::Volatile,
                    Some(_) => record_qos::Durability::TransientLocal,
                },
                deadline_ns: q.deadline().and_then(|policy::Deadline(d)| duration(d)),
                lifespan_ns: q.lifespan().and_then(|l| duration(l.duration)),
                liveliness,
                liveliness_lease_ns: lease,
            }
        })
        .collect()
}

/// The running node. Create with [`PlannerNode::new`], then [`PlannerNode::run`].
pub struct PlannerNode {
    poll: Poll,
    shutdown: ShutdownHandle,
    plan_subscription: Subscription<WireBytes>,
    state_subscription: Subscription<WireBytes>,
    /// `/clock`, subscribed while `use_sim_time` is true.
    clock_subscription: Option<Subscription<Clock>>,
    clock: NodeClock,
    mailbox: Arc<SolverMailbox>,
    solver_done: mpsc::Receiver<()>,
    solver_thread: JoinHandle<()>,
    spinner_thread: JoinHandle<()>,
    /// The scheduler's generation, shared with the solver so that a new plan stops the
    /// solve of the previous one.
    current_generation: Arc<AtomicU64>,
    settings: Arc<Mutex<NodeSettings>>,
    scheduler: Scheduler,
    recording: Arc<Recording>,
    names: TopicNames,
    capture_region: CaptureRegionPublisher,
    /// Peer-triggered warnings, by kind (a fixed set of names).
    throttles: BTreeMap<&'static str, Throttle>,
    started: Instant,
    log: Logger,
    node: Node,
    context: Context,
}

fn lock(settings: &Mutex<NodeSettings>) -> std::sync::MutexGuard<'_, NodeSettings> {
    // A panic elsewhere while holding the lock leaves valid settings behind (every
    // update is validated before it is applied), so a poisoned lock is still usable.
    settings.lock().unwrap_or_else(|p| p.into_inner())
}

fn poll_error(e: std::io::Error) -> String {
    format!("cannot register with the poll: {e}")
}

/// The DDS participant on `domain_id`, with DDS-Security when the environment (and
/// `--enclave`) asks for it.
fn participant(
    domain_id: u16,
    enclave: Option<&str>,
) -> Result<(Context, crate::security::Security), String> {
    let (options, security) =
        crate::security::context_options_from_env(domain_id, enclave, &Logger::stderr_only())?;
    let context = Context::with_options(options).map_err(|e| {
        format!(
            "cannot create the DDS participant{}: {e:?}",
            match &security {
                crate::security::Security::Secure(enclave) =>
                    format!(" with the enclave {}", enclave.dir.display()),
                _ => String::new(),
            }
        )
    })?;
    Ok((context, security))
}

/// What the recordings say about DDS-Security (`dds_security`); empty when off.
fn recorded_security(security: &crate::security::Security) -> String {
    match security {
        crate::security::Security::Secure(e) => format!(
            "SROS2 enclave {} ({}): the messages are recorded decrypted",
            e.name, e.subject
        ),
        crate::security::Security::Unsecured { .. } => {
            "off: ROS_SECURITY_ENABLE=true but Permissive without a valid enclave".into()
        }
        crate::security::Security::Off => String::new(),
    }
}

/// The node's options: its parameters declared with the `initial` values; a set is
/// tried on a copy of `settings` (the reason goes back to the setter), then applied,
/// recorded, and the main loop woken to follow it.
fn parameter_options(
    initial: &NodeSettings,
    settings: &Arc<Mutex<NodeSettings>>,
    recording: &Arc<Recording>,
    waker: &Arc<Waker>,
) -> NodeOptions {
    let mut options = NodeOptions::new().enable_rosout(true);
    for (name, value) in super::params::declarations(initial) {
        options = options.declare_parameter(&name, value);
    }
    let validated = Arc::clone(settings);
    let applied = Arc::clone(settings);
    let recorded = Arc::clone(recording);
    let waker = Arc::clone(waker);
    options
        .parameter_validator(Box::new(move |name, value| {
            super::params::set_parameter(&mut lock(&validated).clone(), name, value).map(|_| ())
        }))
        .parameter_set_action(Box::new(move |name, value| {
            let mut settings = lock(&applied);
            let changed = super::params::set_parameter(&mut settings, name, value)?;
            if changed {
                eprintln!(
                    "[INFO] [{NODE_NAME}] parameter {name} = {value:?} (applies to the next solve)"
                );
                recorded.parameters_changed(&settings);
                // The main loop follows record_path, the clock and the rate on waking.
                let _ = waker.wake();
            }
            Ok(())
        }))
}

/// The plan and state subscriptions, registered with the poll: a bounded DDS cache,
/// the samples' bytes as they came.
fn subscribe_inputs(
    context: &Context,
    node: &mut Node,
    names: &TopicNames,
    poll: &Poll,
) -> Result<(Subscription<WireBytes>, Subscription<WireBytes>), String> {
    let plan_topic = wire::bounded_topic(
        context,
        &names.contact_plan,
        &graph::CONTACT_PLAN.message_type(),
        &graph::CONTACT_PLAN.qos,
    )?;
    let state_topic = wire::bounded_topic(
        context,
        &names.state,
        &graph::STATE.message_type(),
        &graph::STATE.qos,
    )?;
    let mut plan = node
        .create_subscription::<WireBytes>(&plan_topic, None)
        .map_err(|e| create_error("the contact plan subscription", e))?;
    let mut state = node
        .create_subscription::<WireBytes>(&state_topic, None)
        .map_err(|e| create_error("the state subscription", e))?;
    poll.registry()
        .register(&mut plan, PLAN_READY, Interest::READABLE)
        .map_err(poll_error)?;
    poll.registry()
        .register(&mut state, STATE_READY, Interest::READABLE)
        .map_err(poll_error)?;
    Ok((plan, state))
}

/// The capture region's writer (latched) and its thread.
fn start_capture_region(
    node: &mut Node,
    names: &TopicNames,
    recording: &Arc<Recording>,
    log: &Logger,
) -> Result<CaptureRegionPublisher, String> {
    CaptureRegionPublisher::start(
        publisher(
            node,
            &graph::CAPTURE_REGION,
            &names.capture_region,
            "capture region",
        )?,
        Arc::clone(recording),
        names.capture_region.clone(),
        log.clone(),
    )
}

/// The spinner (parameter services, graph bookkeeping) on a thread of its own; it
/// ends when the node is dropped.
fn spawn_spinner(node: &mut Node, log: &Logger) -> Result<JoinHandle<()>, String> {
    let spinner = node
        .spinner()
        .map_err(|e| format!("cannot start the spinner: {e:?}"))?;
    let log = log.clone();
    std::thread::Builder::new()
        .name("ros2-spinner".into())
        .spawn(move || {
            if let Err(e) = futures::executor::block_on(spinner.spin()) {
                log.error(&format!("spinner stopped: {e:?}"));
            }
        })
        .map_err(|e| format!("cannot start the spinner thread: {e}"))
}

/// The solver thread, which owns the outputs, and what the main loop keeps of it.
struct SolverThread {
    mailbox: Arc<SolverMailbox>,
    /// One message per job done.
    done: mpsc::Receiver<()>,
    thread: JoinHandle<()>,
    /// The scheduler's generation, shared so that a new plan stops the running solve.
    generation: Arc<AtomicU64>,
}

impl SolverThread {
    fn spawn(outputs: Outputs, waker: Arc<Waker>, log: &Logger) -> Result<SolverThread, String> {
        let generation = Arc::new(AtomicU64::new(0));
        let mailbox = Arc::new(SolverMailbox::default());
        let (done, solver_done) = mpsc::channel();
        let log = log.clone();
        let current = Arc::clone(&generation);
        let requests = Arc::clone(&mailbox);
        let thread = std::thread::Builder::new()
            .name("solver".into())
            .spawn(move || {
                solver_loop(&requests, outputs, current, &log, || {
                    // One per job, and a job is posted only when the solver is idle.
                    let _ = done.send(());
                    let _ = waker.wake();
                })
            })
            .map_err(|e| format!("cannot start the solver thread: {e}"))?;
        Ok(SolverThread {
            mailbox,
            done: solver_done,
            thread,
            generation,
        })
    }
}

/// The node's first log line: where it runs and with what.
fn startup_line(node: &Node, domain_id: u16, names: &TopicNames, s: &NodeSettings) -> String {
    format!(
        "{} on ROS domain {} ({}): {}, {} -> {}, {}, {} (time_step {} s, integrator {}, replan_rate {} Hz, publish_iterations {}, use_sim_time {}, max_state_age {} s, clock_tolerance {} s)",
        node.fully_qualified_name(),
        domain_id,
        super::ROS_DISTRO,
        names.contact_plan,
        names.state,
        names.trajectory,
        names.com_path,
        names.markers,
        s.planner.time_step,
        s.planner.integrator.name(),
        s.replan_rate,
        s.publish_iterations,
        s.use_sim_time,
        s.max_state_age,
        s.clock_tolerance,
    )
}

impl PlannerNode {
    /// The node assembled from `config`: each part below is built once from what it
    /// needs (the participant from the domain and enclave, the names from the
    /// remappings, the recording from the names and the security, the parameters from
    /// the initial settings, the inputs, the outputs, the threads), then the initial
    /// settings in force are followed once by the recording and the clock, as on every
    /// turn of [`PlannerNode::run`].
    pub fn new(config: NodeConfig) -> Result<PlannerNode, String> {
        let NodeConfig {
            namespace,
            domain_id,
            settings: initial,
            remaps,
            enclave,
        } = config;
        let (context, security) = participant(domain_id, enclave.as_deref())?;
        // The poll and its waker come first: the parameter callback wakes the main loop
        // so that a new `record_path` takes effect at once, not at the next message.
        let poll = Poll::new().map_err(|e| format!("cannot create a poll: {e}"))?;
        let waker = Arc::new(Waker::new(poll.registry(), WOKEN).map_err(poll_error)?);
        let names = TopicNames::new(&remaps);
        // Logs to stderr until the node (and its /rosout) exists.
        let recording = Arc::new(
            Recording::new(Logger::stderr_only(), names.published())
                .with_dds_security(recorded_security(&security)),
        );
        let settings = Arc::new(Mutex::new(initial.clone()));
        let options = parameter_options(&initial, &settings, &recording, &waker);
        let node_name = NodeName::new(&namespace, NODE_NAME)
            .map_err(|e| format!("--namespace {namespace:?}: {e:?}"))?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| format!("cannot create the node: {e:?}"))?;
        let log = Logger::with_rosout(node.logging_handle());
        recording.set_logger(log.clone());

        let (plan_subscription, state_subscription) =
            subscribe_inputs(&context, &mut node, &names, &poll)?;
        let outputs = Outputs::create(&mut node, &names, Arc::clone(&recording))?;
        let capture_region = start_capture_region(&mut node, &names, &recording, &log)?;
        let spinner_thread = spawn_spinner(&mut node, &log)?;
        let solver = SolverThread::spawn(outputs, Arc::clone(&waker), &log)?;
        // The settings now in force: the spinner already serves the parameters.
        let now_in_force = lock(&settings).clone();
        log.info(&startup_line(&node, domain_id, &names, &now_in_force));

        let mut this = PlannerNode {
            poll,
            shutdown: ShutdownHandle {
                requested: Arc::new(AtomicBool::new(false)),
                waker,
            },
            plan_subscription,
            state_subscription,
            clock_subscription: None,
            clock: NodeClock::default(),
            mailbox: solver.mailbox,
            solver_done: solver.done,
            solver_thread: solver.thread,
            spinner_thread,
            current_generation: solver.generation,
            settings,
            scheduler: Scheduler::new(),
            recording,
            names,
            capture_region,
            throttles: BTreeMap::new(),
            started: Instant::now(),
            log,
            node,
            context,
        };
        // Recording starts before the first message can be taken.
        this.recording.follow(&now_in_force);
        this.follow_clock(&now_in_force);
        Ok(this)
    }

    pub fn shutdown_handle(&self) -> ShutdownHandle {
        self.shutdown.clone()
    }

    pub fn fully_qualified_name(&self) -> String {
        self.node.fully_qualified_name()
    }

    /// Seconds of the monotonic clock the replan rate is measured on.
    fn steady_now(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    fn warn_throttled(&mut self, kind: &'static str, text: &str) {
        let now = self.steady_now();
        self.throttles
            .entry(kind)
            .or_default()
            .warn(now, WARN_INTERVAL, text, &self.log);
    }

    /// Follows `use_sim_time`: subscribes to /clock while it is true, as rclcpp's
    /// TimeSource does.
    fn follow_clock(&mut self, settings: &NodeSettings) {
        if settings.use_sim_time == self.clock.use_sim_time() {
            return;
        }
        self.clock.set_use_sim_time(settings.use_sim_time);
        if settings.use_sim_time {
            match self.subscribe_clock() {
                Ok(mut subscription) => {
                    match self.poll.registry().register(
                        &mut subscription,
                        CLOCK_READY,
                        Interest::READABLE,
                    ) {
                        Ok(()) => {
                            self.log.info(
                                "use_sim_time: the node's clock is /clock (rosgraph_msgs/Clock); states wait for the first one",
                            );
                            self.clock_subscription = Some(subscription);
                        }
                        Err(e) => self
                            .log
                            .error(&format!("use_sim_time: cannot poll /clock: {e}")),
                    }
                }
                Err(e) => self.log.error(&format!("use_sim_time: {e}")),
            }
        } else if let Some(mut subscription) = self.clock_subscription.take() {
            let _ = self.poll.registry().deregister(&mut subscription);
            self.log
                .info("use_sim_time off: the node's clock is the wall clock");
        }
        // Another time line: what was held was measured on the old one.
        self.scheduler.on_clock_reset();
    }

    fn subscribe_clock(&mut self) -> Result<Subscription<Clock>, String> {
        let topic = wire::bounded_topic(
            &self.context,
            graph::CLOCK.name,
            &graph::CLOCK.message_type(),
            &graph::CLOCK.qos,
        )?;
        self.node
            .create_subscription::<Clock>(&topic, None)
            .map_err(|e| format!("cannot subscribe to /clock: {e:?}"))
    }

    /// Runs until [`ShutdownHandle::request`], then stops the solver, the spinner and
    /// the participant in order, so that peers see the node leave.
    pub fn run(mut self) -> Result<(), String> {
        let mut events = Events::with_capacity(16);
        loop {
            let settings = lock(&self.settings).clone();
            let timeout = self
                .scheduler
                .wait_before_replan(self.steady_now(), &settings)
                // Bounded so that no rate can make the conversion overflow.
                .map(|w| Duration::from_secs_f64(w.clamp(0.0, 86_400.0)));
            if let Err(e) = self.poll.poll(&mut events, timeout) {
                if e.kind() != std::io::ErrorKind::Interrupted {
                    self.log.info("shutting down");
                    self.stop();
                    return Err(format!("poll failed: {e}"));
                }
            }
            if self.shutdown.is_requested() {
                break;
            }
            while self.solver_done.try_recv().is_ok() {
                self.scheduler.on_solver_done();
            }
            let settings = lock(&self.settings).clone();
            self.follow_clock(&settings);
            self.recording.follow(&settings);
            // The clock first (states are judged by it), then states: a state and a
            // plan arriving together then solve at once instead of logging that the
            // plan waits.
            self.take_clock();
            self.take_states(&settings);
            self.take_plans(&settings);
            if let Some(job) = self
                .scheduler
                .next_job(self.steady_now(), &settings, &self.log)
            {
                self.capture_region
                    .offer(&job, settings.capture_region_rate);
                self.mailbox.post_job(job);
            }
        }
        self.log.info("shutting down");
        self.stop();
        Ok(())
    }

    fn take_clock(&mut self) {
        let Some(subscription) = &self.clock_subscription else {
            return;
        };
        let mut jumped = false;
        for _ in 0..MAX_TAKES_PER_WAKE {
            match subscription.take() {
                Ok(Some((clock, _))) => jumped |= self.clock.on_clock(&clock),
                Ok(None) => break,
                Err(_) => break,
            }
        }
        if jumped {
            self.log
                .warn("/clock went back (a simulation restarted?): the states held are forgotten");
            self.scheduler.on_clock_reset();
        }
        let _ = self.shutdown.waker.wake();
    }

    fn take_states(&mut self, settings: &NodeSettings) {
        for _ in 0..MAX_TAKES_PER_WAKE {
            let sample = match self.state_subscription.take() {
                Ok(Some(sample)) => sample,
                Ok(None) => return,
                Err(e) => {
                    self.warn_throttled(
                        "state_read",
                        &format!("cannot read a state from DDS: {e:?}"),
                    );
                    continue;
                }
            };
            let (body, info) = sample;
            let received = wire::decode::<msg::CentroidalState>(body);
            // Recorded as received, valid or not.
            let (context, dds_topic) = (&self.context, format!("rt{}", self.names.state));
            self.recording.record_received(
                &self.names.state,
                schema::CENTROIDAL_STATE,
                received.payload,
                MessageTimes::received_now(source_time_ns(&info)),
                || offered_qos(context, &dds_topic),
            );
            let message = match received.message {
                Ok(m) => m,
                Err(e) => {
                    self.warn_throttled(
                        "state_decode",
                        &format!("ignoring a state that does not decode: {e}"),
                    );
                    continue;
                }
            };
            let now = self.clock.now_ns();
            match StampedState::from_message(&message, now.unwrap_or(0)) {
                Ok(state) => {
                    let verdict = self.scheduler.on_state(state, now, settings);
                    if let Some(reason) = verdict.reason(settings) {
                        let kind = match verdict {
                            StateVerdict::Older { .. } => "state_older",
                            StateVerdict::Future { .. } => "state_future",
                            _ => "state_no_clock",
                        };
                        self.warn_throttled(kind, &reason);
                    }
                }
                Err(e) => self.warn_throttled("state_invalid", &format!("ignoring a state: {e}")),
            }
        }
        // More may be waiting: come back without blocking.
        let _ = self.shutdown.waker.wake();
    }

    fn take_plans(&mut self, settings: &NodeSettings) {
        for _ in 0..MAX_TAKES_PER_WAKE {
            let (body, info) = match self.plan_subscription.take() {
                Ok(Some(sample)) => sample,
                Ok(None) => return,
                Err(e) => {
                    self.warn_throttled(
                        "plan_read",
                        &format!("cannot read a contact plan from DDS: {e:?}"),
                    );
                    continue;
                }
            };
            let received = wire::decode::<msg::ContactPlan>(body);
            let (context, dds_topic) = (&self.context, format!("rt{}", self.names.contact_plan));
            self.recording.record_received(
                &self.names.contact_plan,
                schema::CONTACT_PLAN,
                received.payload,
                MessageTimes::received_now(source_time_ns(&info)),
                || offered_qos(context, &dds_topic),
            );
            match received.message {
                Ok(message) => self.on_plan(message, settings),
                // Nothing to answer: without a plan_id the sender cannot be told.
                Err(e) => self.warn_throttled(
                    "plan_decode",
                    &format!("ignoring a contact plan that does not decode: {e}"),
                ),
            }
        }
        let _ = self.shutdown.waker.wake();
    }

    fn on_plan(&mut self, message: msg::ContactPlan, settings: &NodeSettings) {
        match ActivePlan::from_message(&message, &settings.planner) {
            Ok(plan) => self.scheduler.on_plan(plan, &self.log),
            Err(e) => {
                self.warn_throttled(
                    "plan_invalid",
                    &format!("plan '{}': INVALID_PLAN: {e}", message.plan_id),
                );
                self.scheduler.on_invalid_plan();
                let now = self.clock.now_ns().unwrap_or(0);
                self.mailbox
                    .post_answer(job::invalid_plan_message(&message, &e, now));
            }
        }
        // A solve of the previous plan stops at its next iterate.
        self.current_generation
            .store(self.scheduler.generation(), Ordering::SeqCst);
    }

    fn stop(self) {
        let PlannerNode {
            mailbox,
            solver_thread,
            spinner_thread,
            current_generation,
            plan_subscription,
            state_subscription,
            clock_subscription,
            recording,
            capture_region,
            node,
            context,
            ..
        } = self;
        // Stop a running solve, then let the solver thread drain and exit.
        current_generation.store(u64::MAX, Ordering::SeqCst);
        mailbox.close();
        let _ = solver_thread.join();
        capture_region.stop();
        // Everything published is queued by now: finish the files (summary, footer).
        recording.close();
        drop(plan_subscription);
        drop(state_subscription);
        drop(clock_subscription);
        // Dropping the node stops its spinner.
        drop(node);
        let _ = spinner_thread.join();
        drop(context);
    }
}

fn solver_loop(
    mailbox: &SolverMailbox,
    outputs: Outputs,
    current_generation: Arc<AtomicU64>,
    log: &Logger,
    on_done: impl Fn(),
) {
    let mut warm = job::WarmStart::default();
    let mut replaced = Throttle::default();
    let started = Instant::now();
    while let Some(request) = mailbox.next() {
        match request {
            Request::Publish(m, dropped) => {
                if dropped > 0 {
                    replaced.warn(
                        started.elapsed().as_secs_f64(),
                        WARN_INTERVAL,
                        &format!(
                            "{dropped} INVALID_PLAN answer(s) were replaced by a newer one before they could be published"
                        ),
                        log,
                    );
                }
                outputs.publish(*m, None, 0.0, log)
            }
            Request::Solve(job) => {
                let generation = job.generation;
                if current_generation.load(Ordering::SeqCst) == generation {
                    // Polled inside the running QP too: a new plan or SIGTERM stops it.
                    let current = Arc::clone(&current_generation);
                    let superseded =
                        StopSignal::when(move || current.load(Ordering::SeqCst) != generation);
                    // The markers need the plan the solve uses (what remains of it).
                    let plan = job.plan.clone();
                    let marker_time = job.marker_time;
                    let mut publish = |m: msg::CentroidalTrajectory| {
                        outputs.publish(m, Some(&plan), marker_time, log)
                    };
                    job::solve_job(*job, &mut warm, &superseded, &mut publish, log);
                }
                on_done();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mailbox_holds_one_answer_and_counts_the_replaced_ones() {
        let mailbox = SolverMailbox::default();
        for k in 0..1000 {
            mailbox.post_answer(msg::CentroidalTrajectory {
                plan_id: format!("bad_{k}"),
                ..Default::default()
            });
        }
        mailbox.close();
        match mailbox.next() {
            Some(Request::Publish(m, replaced)) => {
                assert_eq!(m.plan_id, "bad_999");
                assert_eq!(replaced, 999);
            }
            _ => panic!("the newest answer first"),
        }
        assert!(mailbox.next().is_none(), "closed and empty");
    }
}
