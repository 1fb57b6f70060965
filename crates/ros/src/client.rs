//! A Rust client of the planner node (docs/topics.md): publishes contact plans and
//! states, waits for the node by discovery, and awaits trajectories and capture
//! regions with timeouts. The demo (`centroidal demo`), the realtime replay, the benches
//! and the tests talk to the node through it; a Rust robot stack can do the same.
//!
//! ```no_run
//! # use centroidal_ros::client::PlannerClient;
//! # use centroidal_msgs::messages::{CentroidalState, ContactPlan};
//! # use std::time::Duration;
//! # fn run(plan: &ContactPlan, state: &CentroidalState) -> Result<(), Box<dyn std::error::Error>> {
//! let client = PlannerClient::new(0, "my_robot")?;
//! client.wait_for_planner(Duration::from_secs(10))?;
//! let answers = client.plan(plan, state, Duration::from_secs(30), |_| {})?;
//! println!("{}", answers.last().unwrap().status);
//! # Ok(())
//! # }
//! ```
//!
//! Waiting is driven by the participant's discovery events (ros2-client's
//! `Node::status_receiver`, forwarded to a channel by a thread of the client), rechecked
//! at least every `RECHECK` in case an event was coalesced: no fixed sleeps.

use super::capture_region::{PolygonStamped, CAPTURE_REGION};
use super::{message_type, qos};
use centroidal_msgs::messages as msg;
use centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE;
use centroidal_session::topics;
use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
use ros2_client::{
    Client, Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Parameter,
    ParameterValue, Publisher, ServiceMapping, ServiceTypeName, Subscription,
};
use std::fmt;
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// The longest a wait goes without rechecking the matches, events or not.
const RECHECK: Duration = Duration::from_millis(50);
/// How long [`PlannerClient::set_parameter`] waits for a reply before resending.
const PARAMETER_REPLY: Duration = Duration::from_secs(1);
/// How often [`PlannerClient::plan`] repeats its state until the node answers: the
/// node reads states best effort, so one sent before its reader matched this client's
/// writer is lost.
const STATE_REPEAT: Duration = Duration::from_millis(200);

/// What went wrong, with the operation in words.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientError {
    /// DDS refused an operation (creating an entity, writing, reading).
    Dds(String),
    /// Nothing within the timeout.
    Timeout(String),
}

impl fmt::Display for ClientError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ClientError::Dds(e) => write!(f, "{e}"),
            ClientError::Timeout(e) => write!(f, "timed out: {e}"),
        }
    }
}

impl std::error::Error for ClientError {}

/// The discovery events of one node: starts the node's spinner (which keeps its matches,
/// `get_subscription_count` / `get_publisher_count`, up to date) and forwards the
/// node's status events to a channel, which [`Discovery::wait_for`] waits on. The
/// client and `replay --realtime` wait for their matches through it.
pub struct Discovery {
    events: mpsc::Receiver<()>,
    spinner: Option<std::thread::JoinHandle<()>>,
}

impl Discovery {
    /// Starts `node`'s spinner and the event forwarding. Make every entity of the node
    /// first (see [`PlannerClient::with_entities`]). Both threads end when the node is
    /// dropped.
    pub fn start(node: &mut Node) -> Result<Self, ClientError> {
        let spinner = node
            .spinner()
            .map_err(|e| ClientError::Dds(format!("the spinner: {e:?}")))?;
        let spinner = std::thread::spawn(move || {
            let _ = futures::executor::block_on(spinner.spin());
        });
        let (tx, events) = mpsc::channel();
        if let Some(status) = node.status_receiver() {
            // Ends when the node drops its senders or the receiver is gone.
            std::thread::spawn(move || {
                while status.recv_blocking().is_ok() {
                    if tx.send(()).is_err() {
                        break;
                    }
                }
            });
        }
        Ok(Discovery {
            events,
            spinner: Some(spinner),
        })
    }

    /// Blocks until `ready` holds, woken by discovery events (rechecked at least every
    /// 50 ms), or `timeout` passes; the error names `what` did not happen.
    pub fn wait_for(
        &self,
        timeout: Duration,
        what: &str,
        ready: impl Fn() -> bool,
    ) -> Result<(), ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if ready() {
                return Ok(());
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(ClientError::Timeout(format!(
                    "{what} within {:.1} s",
                    timeout.as_secs_f64()
                )));
            }
            // An event or the recheck period, whichever comes first.
            let _ = self.events.recv_timeout(left.min(RECHECK));
        }
    }

    /// Waits for the spinner's thread, which ends once the node has been dropped.
    pub fn join(mut self) {
        if let Some(spinner) = self.spinner.take() {
            let _ = spinner.join();
        }
    }
}

/// How the client subscribes.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// History depth of the trajectory reader: deeper than the node's writer (1) so
    /// that iterates arriving in a burst (`publish_iterations`) are all kept.
    pub trajectory_depth: usize,
    /// Subscribe to `/centroidal/capture_region` too.
    pub capture_region: bool,
    /// The planner node's fully qualified name (`/centroidal_planner` in the root
    /// namespace), for a client of its `set_parameters` service
    /// ([`PlannerClient::set_parameter`]); `None`: no parameter client.
    pub parameters_of: Option<String>,
}

impl Default for ClientOptions {
    fn default() -> Self {
        ClientOptions {
            trajectory_depth: 100,
            capture_region: false,
            parameters_of: None,
        }
    }
}

/// One participant with a node of its own, a writer for plans and for states, a reader
/// of trajectories (and of capture regions). The entities are public for callers that
/// need more than the methods offer (their QoS are those of docs/topics.md).
pub struct PlannerClient {
    pub plan_writer: Publisher<msg::ContactPlan>,
    pub state_writer: Publisher<msg::CentroidalState>,
    pub trajectory_reader: Subscription<msg::CentroidalTrajectory>,
    pub region_reader: Option<Subscription<PolygonStamped>>,
    /// With [`ClientOptions::parameters_of`].
    pub parameter_client: Option<Client<SetParametersRequest, SetParametersResponse>>,
    pub node: Node,
    discovery: Discovery,
    // Last, so that the node and its endpoints are dropped before the context.
    _context: Context,
}

impl PlannerClient {
    /// A client on ROS domain `domain_id` whose node is `/<name>`.
    pub fn new(domain_id: u16, name: &str) -> Result<Self, ClientError> {
        Self::with_options(domain_id, name, ClientOptions::default())
    }

    pub fn with_options(
        domain_id: u16,
        name: &str,
        options: ClientOptions,
    ) -> Result<Self, ClientError> {
        Self::from_context_options(ContextOptions::new().domain_id(domain_id), name, options)
    }

    /// A client whose participant is made with `context` (the domain, and DDS-Security
    /// from `security::context_options_from_env` for an SROS2 enclave).
    pub fn from_context_options(
        context: ContextOptions,
        name: &str,
        options: ClientOptions,
    ) -> Result<Self, ClientError> {
        Self::with_entities(context, name, options, |_| Ok(())).map(|(client, ())| client)
    }

    /// Like [`Self::from_context_options`], with entities of the caller's own (a
    /// `/clock` writer, parameter clients) made by `make` on the client's node, which
    /// returns them; wait for their matches with [`Self::wait_for`].
    ///
    /// They are made, like the client's own, before the spinner starts. (RustDDS's
    /// `Publisher::create_datawriter` held the publisher's lock while a writer whose
    /// creation failed after it was built was dropped, and that drop took the same lock
    /// again: a hang instead of an error, seen in the tests when a writer was made while
    /// the spinner was running. vendor/rustdds-0.15.1-publisher-lock.patch makes the
    /// creation without the lock, so such a failure is now returned.)
    pub fn with_entities<T>(
        context: ContextOptions,
        name: &str,
        options: ClientOptions,
        make: impl FnOnce(&mut Node) -> Result<T, ros2_client::CreateError>,
    ) -> Result<(Self, T), ClientError> {
        let dds = |what: &str, e: ros2_client::CreateError| {
            ClientError::Dds(format!("planner client: {what}: {e:?}"))
        };
        let context = Context::with_options(context).map_err(|e| dds("the DDS participant", e))?;
        let node_name = NodeName::new("/", name)
            .map_err(|e| ClientError::Dds(format!("planner client: node name {name:?}: {e:?}")))?;
        let mut node = context
            .new_node(
                node_name,
                NodeOptions::new()
                    .enable_rosout(false)
                    .start_parameter_services(false),
            )
            .map_err(|e| ClientError::Dds(format!("planner client: the node: {e:?}")))?;
        let topic_name = |base: &str| {
            Name::new(topics::TOPIC_NAMESPACE, base)
                .map_err(|e| ClientError::Dds(format!("topic {base}: {e:?}")))
        };
        let topic =
            |node: &mut Node, base: &str, ty: MessageTypeName, q: ros2_client::QosProfile| {
                node.create_topic(&topic_name(base)?, ty, &q)
                    .map_err(|e| dds(base, e))
            };
        let plan_topic = topic(
            &mut node,
            topics::CONTACT_PLAN,
            message_type::<msg::ContactPlan>(),
            qos::latched(),
        )?;
        let state_topic = topic(
            &mut node,
            topics::STATE,
            message_type::<msg::CentroidalState>(),
            qos::state_writer(),
        )?;
        let trajectory_topic = topic(
            &mut node,
            topics::TRAJECTORY,
            message_type::<msg::CentroidalTrajectory>(),
            qos::latched(),
        )?;
        let plan_writer = node
            .create_publisher(&plan_topic, None)
            .map_err(|e| dds("the plan writer", e))?;
        let state_writer = node
            .create_publisher(&state_topic, None)
            .map_err(|e| dds("the state writer", e))?;
        let depth = options.trajectory_depth.max(1);
        let trajectory_reader = node
            .create_subscription(
                &trajectory_topic,
                Some(qos::latched().history(ros2_client::qos::History::KeepLast { depth })),
            )
            .map_err(|e| dds("the trajectory reader", e))?;
        let region_reader = if options.capture_region {
            let region_topic = topic(
                &mut node,
                CAPTURE_REGION,
                message_type::<msg::PolygonStamped>(),
                qos::latched(),
            )?;
            Some(
                node.create_subscription(&region_topic, None)
                    .map_err(|e| dds("the capture region reader", e))?,
            )
        } else {
            None
        };
        let parameter_client = match &options.parameters_of {
            Some(planner) => {
                let service_name = Name::new(planner, "set_parameters").map_err(|e| {
                    ClientError::Dds(format!("planner client: node {planner:?}: {e:?}"))
                })?;
                let service_qos = ros2_client::QosProfile::publisher_default()
                    .history(ros2_client::qos::History::KeepLast { depth: 1 });
                Some(
                    node.create_client(
                        ServiceMapping::Enhanced,
                        &service_name,
                        &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
                        service_qos.clone(),
                        service_qos,
                    )
                    .map_err(|e| dds("the SetParameters client", e))?,
                )
            }
            None => None,
        };
        let extra = make(&mut node).map_err(|e| dds("the caller's entities", e))?;
        // The spinner keeps the matches (get_subscription_count) and the discovery
        // events; it ends when the node is dropped. Started last (see above).
        let discovery = Discovery::start(&mut node)
            .map_err(|e| ClientError::Dds(format!("planner client: {e}")))?;
        Ok((
            PlannerClient {
                plan_writer,
                state_writer,
                trajectory_reader,
                region_reader,
                parameter_client,
                node,
                discovery,
                _context: context,
            },
            extra,
        ))
    }

    /// Blocks until `ready` holds, woken by discovery events (rechecked at least every
    /// 50 ms), or `timeout` passes; the error names `what` did not happen.
    pub fn wait_for(
        &self,
        timeout: Duration,
        what: &str,
        ready: impl Fn(&Self) -> bool,
    ) -> Result<(), ClientError> {
        self.discovery.wait_for(timeout, what, || ready(self))
    }

    /// Waits until the node's plan and state readers match this client's writers and
    /// its trajectory writer matches the client's reader (and the capture region's,
    /// when subscribed).
    pub fn wait_for_planner(&self, timeout: Duration) -> Result<(), ClientError> {
        self.wait_for(timeout, "the planner node was not discovered", |c| {
            c.plan_writer.get_subscription_count(&c.node) > 0
                && c.state_writer.get_subscription_count(&c.node) > 0
                && c.trajectory_reader.get_publisher_count(&c.node) > 0
                && c.region_reader
                    .as_ref()
                    .is_none_or(|r| r.get_publisher_count(&c.node) > 0)
        })
    }

    /// Sets one parameter of the planner node, as `ros2 param set` does (with
    /// [`ClientOptions::parameters_of`]): waits for its `set_parameters` service by
    /// discovery events, then sends the request until it is answered (a request can
    /// still be lost while the service's reader has not matched this writer, which
    /// discovery may report later than the other way round). Returns whether the node
    /// accepted the value, and its reason when it did not.
    pub fn set_parameter(
        &self,
        name: &str,
        value: ParameterValue,
        timeout: Duration,
    ) -> Result<(bool, String), ClientError> {
        use futures::FutureExt;
        let client = self
            .parameter_client
            .as_ref()
            .ok_or_else(|| ClientError::Dds("the client was made without parameters_of".into()))?;
        let started = Instant::now();
        self.wait_for(timeout, "the planner's set_parameters service", |c| {
            // Resolves at once when both sides are matched (the future is polled once).
            client.wait_for_service(&c.node).now_or_never().is_some()
        })?;
        let request = || SetParametersRequest {
            parameter: vec![Parameter {
                name: name.into(),
                value: value.clone(),
            }
            .into()],
        };
        loop {
            let left = timeout.saturating_sub(started.elapsed());
            if left.is_zero() {
                return Err(ClientError::Timeout(format!(
                    "no SetParameters reply for {name} within {:.1} s",
                    timeout.as_secs_f64()
                )));
            }
            let id = client
                .send_request(request())
                .map_err(|e| ClientError::Dds(format!("cannot send SetParameters: {e:?}")))?;
            let reply = self.next(left.min(PARAMETER_REPLY), "no SetParameters reply", || {
                loop {
                    match client.receive_response() {
                        Ok(Some((rid, response))) if rid == id => return Ok(Some(response)),
                        // An answer to an earlier, resent request.
                        Ok(Some(_)) => continue,
                        Ok(None) => return Ok(None),
                        Err(e) => {
                            return Err(ClientError::Dds(format!(
                                "cannot read a SetParameters reply: {e:?}"
                            )))
                        }
                    }
                }
            });
            match reply {
                Ok(response) => {
                    let r = response.results.first().ok_or_else(|| {
                        ClientError::Dds("a SetParameters reply without a result".into())
                    })?;
                    return Ok((r.successful, r.reason.clone()));
                }
                Err(ClientError::Timeout(_)) => continue,
                Err(e) => return Err(e),
            }
        }
    }

    pub fn publish_plan(&self, plan: &msg::ContactPlan) -> Result<(), ClientError> {
        self.plan_writer
            .publish(plan.clone())
            .map_err(|e| ClientError::Dds(format!("cannot publish the plan: {e:?}")))
    }

    pub fn publish_state(&self, state: &msg::CentroidalState) -> Result<(), ClientError> {
        self.state_writer
            .publish(state.clone())
            .map_err(|e| ClientError::Dds(format!("cannot publish the state: {e:?}")))
    }

    /// The next trajectory received, if one is waiting.
    pub fn take_trajectory(&self) -> Result<Option<msg::CentroidalTrajectory>, ClientError> {
        self.trajectory_reader
            .take()
            .map(|t| t.map(|(m, _)| m))
            .map_err(|e| ClientError::Dds(format!("cannot read a trajectory: {e:?}")))
    }

    /// The next trajectory, waiting at most `timeout` for one.
    pub fn next_trajectory(
        &self,
        timeout: Duration,
    ) -> Result<msg::CentroidalTrajectory, ClientError> {
        let reader = &self.trajectory_reader;
        self.next(timeout, "no trajectory", || {
            reader
                .take()
                .map(|t| t.map(|(m, _)| m))
                .map_err(|e| ClientError::Dds(format!("cannot read a trajectory: {e:?}")))
        })
    }

    /// The next capture region (with [`ClientOptions::capture_region`]).
    pub fn next_region(&self, timeout: Duration) -> Result<PolygonStamped, ClientError> {
        let reader = self
            .region_reader
            .as_ref()
            .ok_or_else(|| ClientError::Dds("the client was made without capture_region".into()))?;
        self.next(timeout, "no capture region", || {
            reader
                .take()
                .map(|t| t.map(|(m, _)| m))
                .map_err(|e| ClientError::Dds(format!("cannot read a capture region: {e:?}")))
        })
    }

    fn next<T>(
        &self,
        timeout: Duration,
        what: &str,
        take: impl Fn() -> Result<Option<T>, ClientError>,
    ) -> Result<T, ClientError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(m) = take()? {
                return Ok(m);
            }
            if Instant::now() >= deadline {
                return Err(ClientError::Timeout(format!(
                    "{what} within {:.1} s",
                    timeout.as_secs_f64()
                )));
            }
            // The readers offer no blocking take; a millisecond is below what a solve or
            // a DDS round trip takes.
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Publishes `state` then `plan`, and collects the trajectories of `plan.plan_id`
    /// (each passed to `on_trajectory` as it arrives) until the node's final answer
    /// for it, which is the last one returned. The state is repeated until the first
    /// answer arrives, as a state estimator would keep publishing.
    pub fn plan(
        &self,
        plan: &msg::ContactPlan,
        state: &msg::CentroidalState,
        timeout: Duration,
        mut on_trajectory: impl FnMut(&msg::CentroidalTrajectory),
    ) -> Result<Vec<msg::CentroidalTrajectory>, ClientError> {
        let started = Instant::now();
        let mut received = Vec::new();
        let mut last_state: Option<Instant> = None;
        let mut plan_sent = false;
        loop {
            if received.is_empty() && last_state.is_none_or(|t| t.elapsed() >= STATE_REPEAT) {
                self.publish_state(state)?;
                last_state = Some(Instant::now());
            }
            // The plan after the first state, so that the node can solve it at once.
            if !plan_sent {
                self.publish_plan(plan)?;
                plan_sent = true;
            }
            let left = timeout.saturating_sub(started.elapsed());
            if left.is_zero() {
                return Err(ClientError::Timeout(format!(
                    "no final trajectory for plan '{}' within {:.1} s ({} intermediate ones received)",
                    plan.plan_id,
                    timeout.as_secs_f64(),
                    received.len()
                )));
            }
            let m = match self.next_trajectory(left.min(STATE_REPEAT)) {
                Ok(m) => m,
                Err(ClientError::Timeout(_)) => continue,
                Err(e) => return Err(e),
            };
            if m.plan_id != plan.plan_id {
                continue;
            }
            on_trajectory(&m);
            // A prefix: a recording error is appended to every message.
            let is_final = !m.message.starts_with(INTERMEDIATE_ITERATE_MESSAGE);
            received.push(m);
            if is_final {
                return Ok(received);
            }
        }
    }
}
