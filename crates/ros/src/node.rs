//! The DDS side of the node: one ros2-client participant with the three topics of
//! INTERFACE.md, the parameter services (through the spinner), and a main loop that
//! hands work to the solver thread so that DDS keeps being serviced during a solve.
//!
//! Threads: the main loop (this module, `mio` polling the two subscriptions and a
//! waker), the spinner (parameter services, graph bookkeeping), the solver (which owns
//! the trajectory publisher), the recorder's (see [`super::recording`]), and RustDDS's
//! own threads.

use super::params::NodeSettings;
use super::recording::{self, Recording};
use super::visualization::{self, MarkerArray, Path};
use super::{default_topic, qos, remapped, split_topic_name, type_name, Logger, Remap, NODE_NAME};
use centroidal_core::model;
use centroidal_core::solve::StopSignal;
use centroidal_msgs::{convert, messages as msg};
use centroidal_record::{schema, MessageTimes};
use centroidal_session::planning::{self, ActivePlan, Scheduler, SolveJob, StampedState};
use centroidal_session::topics::{COM_PATH, CONTACT_PLAN, MARKERS, STATE, TRAJECTORY};
use ros2_client::dds::rustdds::mio1::{Events, Interest, Poll, Token, Waker};
use ros2_client::{
    Context, ContextOptions, Name, Node, NodeName, NodeOptions, ParameterValue, Publisher,
    Subscription,
};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

const PLAN_READY: Token = Token(0);
const STATE_READY: Token = Token(1);
const WOKEN: Token = Token(2);

/// Most samples taken from one subscription per wake-up, so a flooding peer cannot
/// starve the rest of the loop (the remainder is taken on the next round).
const MAX_TAKES_PER_WAKE: usize = 64;

/// How the node is started.
#[derive(Debug, Clone)]
pub struct NodeConfig {
    /// ROS namespace of the node (its parameter services live under it); "/" = root.
    pub namespace: String,
    pub domain_id: u16,
    /// Initial parameter values (defaults, then a parameters file).
    pub settings: NodeSettings,
    /// `use_sim_time` from a parameters file.
    pub use_sim_time: Option<bool>,
    /// Topic remappings (`--remap FROM:=TO`), applied to the default names.
    pub remaps: Vec<Remap>,
}

impl Default for NodeConfig {
    fn default() -> Self {
        NodeConfig {
            namespace: "/".into(),
            domain_id: 0,
            settings: NodeSettings::default(),
            use_sim_time: None,
            remaps: Vec::new(),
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

enum SolverRequest {
    Solve(Box<SolveJob>),
    /// A trajectory with no plan behind it (INVALID_PLAN): published with an empty
    /// path and markers that clear the view.
    Publish(Box<msg::CentroidalTrajectory>),
}

/// The full (remapped) names of the node's topics, as they are recorded.
#[derive(Debug, Clone)]
struct TopicNames {
    contact_plan: String,
    state: String,
    trajectory: String,
    com_path: String,
    markers: String,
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

/// The running node. Create with [`PlannerNode::new`], then [`PlannerNode::run`].
pub struct PlannerNode {
    poll: Poll,
    shutdown: ShutdownHandle,
    plan_subscription: Subscription<msg::ContactPlan>,
    state_subscription: Subscription<msg::CentroidalState>,
    solver_requests: mpsc::Sender<SolverRequest>,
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
    log: Logger,
    node: Node,
    _context: Context,
}

fn wall_time() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

fn lock(settings: &Mutex<NodeSettings>) -> std::sync::MutexGuard<'_, NodeSettings> {
    // A panic elsewhere while holding the lock leaves valid settings behind (every
    // update is validated before it is applied), so a poisoned lock is still usable.
    settings.lock().unwrap_or_else(|p| p.into_inner())
}

impl PlannerNode {
    pub fn new(config: NodeConfig) -> Result<PlannerNode, String> {
        let context = Context::with_options(ContextOptions::new().domain_id(config.domain_id))
            .map_err(|e| format!("cannot create the DDS participant: {e:?}"))?;
        let settings = Arc::new(Mutex::new(config.settings.clone()));
        // The poll and its waker come first: the parameter callback wakes the main loop
        // so that a new `record_path` takes effect at once, not at the next message.
        let poll = Poll::new().map_err(|e| format!("cannot create a poll: {e}"))?;
        let io = |e: std::io::Error| format!("cannot register with the poll: {e}");
        let waker = Arc::new(Waker::new(poll.registry(), WOKEN).map_err(io)?);
        // Logs to stderr until the node (and its /rosout) exists.
        let recording = Arc::new(Recording::new(Logger::stderr_only()));

        let mut options = NodeOptions::new().enable_rosout(true);
        for (name, value) in super::params::declarations(&config.settings) {
            options = options.declare_parameter(&name, value);
        }
        if let Some(sim) = config.use_sim_time {
            options = options.declare_parameter("use_sim_time", ParameterValue::Boolean(sim));
        }
        let validated = Arc::clone(&settings);
        let applied = Arc::clone(&settings);
        let recorded = Arc::clone(&recording);
        let parameter_waker = Arc::clone(&waker);
        options = options
            .parameter_validator(Box::new(move |name, value| {
                // Try it on a copy: the reason goes back to the setter.
                super::params::set_parameter(&mut lock(&validated).clone(), name, value).map(|_| ())
            }))
            .parameter_set_action(Box::new(move |name, value| {
                let mut settings = lock(&applied);
                let changed = super::params::set_parameter(&mut settings, name, value)?;
                if changed {
                    eprintln!("[INFO] [{NODE_NAME}] parameter {name} = {value:?} (applies to the next solve)");
                    recorded.parameters_changed(&settings);
                    // The main loop follows record_path (and reads the rate) on waking.
                    let _ = parameter_waker.wake();
                }
                Ok(())
            }));
        let node_name = NodeName::new(&config.namespace, NODE_NAME)
            .map_err(|e| format!("--namespace {:?}: {e:?}", config.namespace))?;
        let mut node = context
            .new_node(node_name, options)
            .map_err(|e| format!("cannot create the node: {e:?}"))?;
        let log = Logger::with_rosout(node.logging_handle());
        recording.set_logger(log.clone());

        // The default names, then the command line's remappings.
        let topic_names: Vec<(&str, String)> = [CONTACT_PLAN, STATE, TRAJECTORY, COM_PATH, MARKERS]
            .iter()
            .map(|base| (*base, remapped(&default_topic(base), &config.remaps)))
            .collect();
        let full_name = |base: &str| {
            topic_names
                .iter()
                .find(|(b, _)| *b == base)
                .map(|(_, n)| n.clone())
                .unwrap_or_else(|| default_topic(base))
        };
        let topic_name = |base: &str| {
            let full = full_name(base);
            let (namespace, name) = split_topic_name(&full)?;
            Name::new(&namespace, &name).map_err(|e| format!("topic {full}: {e:?}"))
        };
        let dds = |what: &str, e: ros2_client::CreateError| format!("cannot create {what}: {e:?}");
        let plan_topic = node
            .create_topic(
                &topic_name(CONTACT_PLAN)?,
                type_name("ContactPlan"),
                &qos::latched(),
            )
            .map_err(|e| dds("the contact plan topic", e))?;
        let state_topic = node
            .create_topic(
                &topic_name(STATE)?,
                type_name("CentroidalState"),
                &qos::state_reader(),
            )
            .map_err(|e| dds("the state topic", e))?;
        let trajectory_topic = node
            .create_topic(
                &topic_name(TRAJECTORY)?,
                type_name("CentroidalTrajectory"),
                &qos::latched(),
            )
            .map_err(|e| dds("the trajectory topic", e))?;
        let mut plan_subscription = node
            .create_subscription::<msg::ContactPlan>(&plan_topic, None)
            .map_err(|e| dds("the contact plan subscription", e))?;
        let mut state_subscription = node
            .create_subscription::<msg::CentroidalState>(&state_topic, None)
            .map_err(|e| dds("the state subscription", e))?;
        let trajectory_publisher: Publisher<msg::CentroidalTrajectory> = node
            .create_publisher(&trajectory_topic, None)
            .map_err(|e| dds("the trajectory publisher", e))?;
        // Latched like the trajectory, so that rviz2 started later shows the plan.
        let com_path_topic = node
            .create_topic(
                &topic_name(COM_PATH)?,
                ros2_client::MessageTypeName::new("nav_msgs", "Path"),
                &qos::latched(),
            )
            .map_err(|e| dds("the CoM path topic", e))?;
        let markers_topic = node
            .create_topic(
                &topic_name(MARKERS)?,
                ros2_client::MessageTypeName::new("visualization_msgs", "MarkerArray"),
                &qos::latched(),
            )
            .map_err(|e| dds("the markers topic", e))?;
        let names = TopicNames {
            contact_plan: full_name(CONTACT_PLAN),
            state: full_name(STATE),
            trajectory: full_name(TRAJECTORY),
            com_path: full_name(COM_PATH),
            markers: full_name(MARKERS),
        };
        let outputs = Outputs {
            recording: Arc::clone(&recording),
            names: names.clone(),
            trajectory: trajectory_publisher,
            com_path: node
                .create_publisher(&com_path_topic, None)
                .map_err(|e| dds("the CoM path publisher", e))?,
            markers: node
                .create_publisher(&markers_topic, None)
                .map_err(|e| dds("the markers publisher", e))?,
        };

        poll.registry()
            .register(&mut plan_subscription, PLAN_READY, Interest::READABLE)
            .map_err(io)?;
        poll.registry()
            .register(&mut state_subscription, STATE_READY, Interest::READABLE)
            .map_err(io)?;
        let shutdown = ShutdownHandle {
            requested: Arc::new(AtomicBool::new(false)),
            waker: Arc::clone(&waker),
        };

        let spinner = node
            .spinner()
            .map_err(|e| format!("cannot start the spinner: {e:?}"))?;
        let spinner_log = log.clone();
        let spinner_thread = std::thread::Builder::new()
            .name("ros2-spinner".into())
            .spawn(move || {
                if let Err(e) = futures::executor::block_on(spinner.spin()) {
                    spinner_log.error(&format!("spinner stopped: {e:?}"));
                }
            })
            .map_err(|e| format!("cannot start the spinner thread: {e}"))?;

        let current_generation = Arc::new(AtomicU64::new(0));
        let (solver_requests, requests) = mpsc::channel();
        let (done, solver_done) = mpsc::channel();
        let solver_log = log.clone();
        let generation = Arc::clone(&current_generation);
        let solver_thread = std::thread::Builder::new()
            .name("solver".into())
            .spawn(move || {
                solver_loop(requests, outputs, generation, &solver_log, || {
                    let _ = done.send(());
                    let _ = waker.wake();
                })
            })
            .map_err(|e| format!("cannot start the solver thread: {e}"))?;

        let s = lock(&settings).clone();
        log.info(&format!(
            "{} on ROS domain {}: {}, {} -> {}, {}, {} (time_step {} s, integrator {}, replan_rate {} Hz, publish_iterations {})",
            node.fully_qualified_name(),
            config.domain_id,
            full_name(CONTACT_PLAN),
            full_name(STATE),
            full_name(TRAJECTORY),
            full_name(COM_PATH),
            full_name(MARKERS),
            s.planner.time_step,
            s.planner.integrator.name(),
            s.replan_rate,
            s.publish_iterations
        ));
        // Recording starts before the first message can be taken.
        recording.follow(&s);

        Ok(PlannerNode {
            poll,
            shutdown,
            plan_subscription,
            state_subscription,
            solver_requests,
            solver_done,
            solver_thread,
            spinner_thread,
            current_generation,
            settings,
            scheduler: Scheduler::new(),
            recording,
            names,
            log,
            node,
            _context: context,
        })
    }

    pub fn shutdown_handle(&self) -> ShutdownHandle {
        self.shutdown.clone()
    }

    pub fn fully_qualified_name(&self) -> String {
        self.node.fully_qualified_name()
    }

    /// Runs until [`ShutdownHandle::request`], then stops the solver, the spinner and
    /// the participant in order, so that peers see the node leave.
    pub fn run(mut self) -> Result<(), String> {
        let mut events = Events::with_capacity(16);
        let result = loop {
            let rate = lock(&self.settings).replan_rate;
            let timeout = self.scheduler.wait_before_replan(Instant::now(), rate);
            if let Err(e) = self.poll.poll(&mut events, timeout) {
                if e.kind() != std::io::ErrorKind::Interrupted {
                    break Err(format!("poll failed: {e}"));
                }
            }
            if self.shutdown.is_requested() {
                break Ok(());
            }
            while self.solver_done.try_recv().is_ok() {
                self.scheduler.on_solver_done();
            }
            // States first: a state and a plan arriving together then solve at once
            // instead of logging that the plan waits.
            self.take_states();
            self.take_plans();
            let settings = lock(&self.settings).clone();
            self.recording.follow(&settings);
            if let Some(job) = self
                .scheduler
                .next_job(Instant::now(), &settings, &self.log)
            {
                if self
                    .solver_requests
                    .send(SolverRequest::Solve(Box::new(job)))
                    .is_err()
                {
                    break Err("the solver thread has stopped".into());
                }
            }
        };
        self.log.info("shutting down");
        self.stop();
        result
    }

    fn take_states(&mut self) {
        for _ in 0..MAX_TAKES_PER_WAKE {
            match self.state_subscription.take() {
                Ok(Some((message, info))) => {
                    // Recorded as received, valid or not.
                    self.recording.record(
                        &self.names.state,
                        schema::CENTROIDAL_STATE,
                        &message,
                        MessageTimes::received_now(source_time_ns(&info)),
                    );
                    match StampedState::from_message(&message, wall_time()) {
                        Ok(state) => self.scheduler.on_state(state),
                        Err(e) => self.log.warn(&format!("ignoring a state: {e}")),
                    }
                }
                Ok(None) => return,
                Err(e) => self
                    .log
                    .warn(&format!("cannot read a state from DDS: {e:?}")),
            }
        }
        // More may be waiting: come back without blocking.
        let _ = self.shutdown.waker.wake();
    }

    fn take_plans(&mut self) {
        for _ in 0..MAX_TAKES_PER_WAKE {
            match self.plan_subscription.take() {
                Ok(Some((message, info))) => {
                    self.recording.record(
                        &self.names.contact_plan,
                        schema::CONTACT_PLAN,
                        &message,
                        MessageTimes::received_now(source_time_ns(&info)),
                    );
                    self.on_plan(message)
                }
                Ok(None) => return,
                Err(e) => self
                    .log
                    .warn(&format!("cannot read a contact plan from DDS: {e:?}")),
            }
        }
        let _ = self.shutdown.waker.wake();
    }

    fn on_plan(&mut self, message: msg::ContactPlan) {
        let planner_settings = lock(&self.settings).planner.clone();
        let validated = convert::contact_plan(&message).and_then(|plan| {
            planning::check_knot_budget(&plan, &planner_settings)?;
            Ok(plan)
        });
        match validated {
            Ok(plan) => {
                let start =
                    (!message.header.stamp.is_zero()).then(|| message.header.stamp.seconds());
                self.scheduler.on_plan(
                    ActivePlan {
                        plan_id: message.plan_id.clone(),
                        frame_id: planning::frame_id(&message),
                        plan,
                        start,
                    },
                    &self.log,
                );
            }
            Err(e) => {
                self.log
                    .warn(&format!("plan '{}': INVALID_PLAN: {e}", message.plan_id));
                self.scheduler.on_invalid_plan();
                let answer = planning::invalid_plan_message(&message, &e, wall_time());
                let _ = self
                    .solver_requests
                    .send(SolverRequest::Publish(Box::new(answer)));
            }
        }
        // A solve of the previous plan stops at its next iterate.
        self.current_generation
            .store(self.scheduler.generation(), Ordering::SeqCst);
    }

    fn stop(self) {
        let PlannerNode {
            solver_requests,
            solver_thread,
            spinner_thread,
            current_generation,
            plan_subscription,
            state_subscription,
            recording,
            node,
            _context,
            ..
        } = self;
        // Stop a running solve, then let the solver thread drain and exit.
        current_generation.store(u64::MAX, Ordering::SeqCst);
        drop(solver_requests);
        let _ = solver_thread.join();
        // Everything published is queued by now: finish the files (summary, footer).
        recording.close();
        drop(plan_subscription);
        drop(state_subscription);
        // Dropping the node stops its spinner.
        drop(node);
        let _ = spinner_thread.join();
        drop(_context);
    }
}

fn solver_loop(
    requests: mpsc::Receiver<SolverRequest>,
    outputs: Outputs,
    current_generation: Arc<AtomicU64>,
    log: &Logger,
    on_done: impl Fn(),
) {
    let mut warm = planning::WarmStart::default();
    while let Ok(request) = requests.recv() {
        match request {
            SolverRequest::Publish(m) => outputs.publish(*m, None, 0.0, log),
            SolverRequest::Solve(job) => {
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
                    planning::solve_job(*job, &mut warm, &superseded, &mut publish, log);
                }
                on_done();
            }
        }
    }
}
