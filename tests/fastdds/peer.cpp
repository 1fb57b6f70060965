// An independent Fast DDS peer for `centroidal node` (eProsima Fast DDS 2.9, Debian's
// libfastrtps), speaking as an rmw_fastrtps stack would: the types generated from msg/
// by rosidl and fastddsgen under rmw_fastrtps' names
// (`centroidal_msgs::msg::dds_::CentroidalTrajectory_`, ...), CDR little endian, the
// participant's default transports (shared memory + UDPv4), the QoS of docs/topics.md,
// and the parameter service through rmw_fastrtps' request/reply mapping.
//
//   peer session PLAN.cdr STATE.cdr
//       The exchange of tests/python/dds_peer.py, plus SetParameters: plan, state
//       (best effort), trajectory checked against the exact dynamics, replan from a
//       later state, an invalid plan (INVALID_PLAN naming the field), SetParameters
//       `time_step` (refused when negative, accepted at 0.05), and a new plan whose
//       knots are 0.05 s apart (plan ids fastdds_peer_good_1, fastdds_peer_invalid,
//       fastdds_peer_good_2, each followed by $CENTROIDAL_FASTDDS_PLAN_SUFFIX).
//       PLAN.cdr / STATE.cdr: a ContactPlan and a CentroidalState as ROS 2 CDR
//       payloads (encapsulation header + body), decoded here with the generated types. Prints "ok: ..." lines, then PASS (exit 0) or
//       "FAIL: ..." (exit 1).
//   peer listen
//       Subscribes to /centroidal/trajectory with the node's QoS and prints, for every
//       sample, "RECV <plan_id> <unix ns when the reader had it> <knots>" (the time is
//       taken in on_data_available, before the sample is decoded), and "MATCHED n" when
//       the number of matched writers changes. Ends when its standard input closes.
//       With CENTROIDAL_LISTEN_DUMP=DIR, each sample is also written, serialized again
//       from the decoded value, to DIR/<plan_id>.cdr before its RECV line.
//
//   peer probe PLAN.cdr STATE.cdr PLAN_ID SECONDS TIME_STEP
//       For the security tests: creates the session's endpoints, reporting each one
//       that the participant refuses ("ENDPOINT <name> refused"), publishes the plan
//       as PLAN_ID and the state every 0.2 s, and tries SetParameters time_step =
//       TIME_STEP once a second until answered, for SECONDS; then prints "PROBE matched=<endpoints matched>
//       trajectory=<0|1> parameter=<none|set|refused>" (trajectory: one for PLAN_ID
//       came) and exits 0. A participant refused at its creation prints
//       "PROBE participant refused" and exits 0.
//
//   peer talk trajectory|plan FILE.cdr...
//       Publishes each file (a CentroidalTrajectory or a ContactPlan as a ROS 2 CDR
//       payload, decoded with the generated type and written as such) on
//       /centroidal/trajectory or /centroidal/contact_plan, with the node's QoS but a
//       history as deep as the files, once a reader matched (within 60 s); prints
//       "MATCHED n" then "SENT <plan_id> <bytes>" for each, and stays (its writer
//       serving repairs and late joiners) until its standard input closes.
//
//   peer listen-raw TOPIC TYPE
//   peer talk-raw TOPIC TYPE FILE.cdr...
//       The same with the samples as bytes, for a type the peer was not generated
//       for (visualization_msgs/MarkerArray): the DDS topic and type names as given, each
//       sample's serialized payload (encapsulation header + body) as it is, neither
//       decoded nor padded. listen-raw prints "RECV <n> <bytes>" for the n-th sample
//       (from 0) and, with CENTROIDAL_LISTEN_DUMP=DIR, first writes its bytes to
//       DIR/<n>.cdr; talk-raw publishes the files as talk does and prints
//       "SENT <n> <bytes>" for each.
//
// Every mode prints "PARTICIPANT <GUID prefix, 24 hex digits>" once its participant
// exists.
// Standard output holds only these lines; Fast DDS's own log goes to stderr.
//
// DDS-Security (SROS2): with CENTROIDAL_FASTDDS_ENCLAVE=DIR, an SROS2 enclave directory
// (identity_ca.cert.pem, cert.pem, key.pem, permissions_ca.cert.pem, governance.p7s,
// permissions.p7s), the participant runs Fast DDS's builtin plugins with the properties
// rmw_fastrtps sets for an enclave (rmw_dds_common security.cpp, Fast DDS's XML
// profile `<propertiesPolicy>`): dds.sec.auth.plugin builtin.PKI-DH,
// dds.sec.access.plugin builtin.Access-Permissions, dds.sec.crypto.plugin
// builtin.AES-GCM-GMAC and their files.
//
// The domain is ROS_DOMAIN_ID (default 0). For diagnosis only,
// CENTROIDAL_FASTDDS_RCVBUF=BYTES replaces the default transports by shared memory plus
// a UDPv4 transport with that socket receive buffer (Fast DDS keeps the system
// default, 208 KiB on Linux, where Cyclone DDS asks for 1 MiB).
//
// rmw_fastrtps' service mapping (rmw_fastrtps_shared_cpp, rmw_request.cpp /
// rmw_response.cpp / custom_client_info.hpp): a request is written on
// rq/<service>Request with the inline QoS PID_RELATED_SAMPLE_IDENTITY = {the client's
// response reader GUID, SEQUENCENUMBER_UNKNOWN}; its id is the request's own
// sample identity. The reply on rr/<service>Reply carries PID_RELATED_SAMPLE_IDENTITY =
// {that id's GUID, its sequence number}, and the client accepts it when the GUID is its
// response reader's or its request writer's.

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/publisher/qos/DataWriterQos.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/subscriber/DataReaderListener.hpp>
#include <fastdds/dds/subscriber/SampleInfo.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/subscriber/qos/DataReaderQos.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>
#include <fastdds/rtps/common/WriteParams.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/shared_mem/SharedMemTransportDescriptor.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <functional>
#include <iostream>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "ros_typesPubSubTypes.h"

using namespace eprosima::fastdds::dds;
using eprosima::fastrtps::rtps::SampleIdentity;
using eprosima::fastrtps::rtps::SequenceNumber_t;
using eprosima::fastrtps::rtps::WriteParams;

namespace cm = centroidal_msgs::msg::dds_;
namespace gm = geometry_msgs::msg::dds_;
namespace rcl = rcl_interfaces::msg::dds_;
namespace rcls = rcl_interfaces::srv::dds_;

using Clock = std::chrono::steady_clock;

struct CheckFailed : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ParticipantRefused : std::runtime_error {
  ParticipantRefused() : std::runtime_error("cannot create the DDS participant") {}
};

static void check(bool condition, const std::string& what) {
  if (!condition) throw CheckFailed(what);
  std::cout << "ok: " << what << std::endl;
}

static std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// --- CDR files --------------------------------------------------------------------
template <class PubSubType, class T>
static T load_cdr(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw CheckFailed("cannot read " + path);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  eprosima::fastrtps::rtps::SerializedPayload_t payload(static_cast<uint32_t>(bytes.size()));
  std::copy(bytes.begin(), bytes.end(), payload.data);
  payload.length = static_cast<uint32_t>(bytes.size());
  T value;
  PubSubType type;
  if (!type.deserialize(&payload, &value)) throw CheckFailed("cannot decode " + path);
  return value;
}

// --- small vector algebra ------------------------------------------------------------
using V3 = std::array<double, 3>;
static V3 v(const gm::Point_& p) { return {p.x(), p.y(), p.z()}; }
static V3 v(const gm::Vector3_& p) { return {p.x(), p.y(), p.z()}; }
static V3 operator+(V3 a, V3 b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
static V3 operator-(V3 a, V3 b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
static V3 operator*(double s, V3 a) { return {s * a[0], s * a[1], s * a[2]}; }
static V3 cross(V3 a, V3 b) {
  return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
static double max_abs(V3 a) { return std::max({std::fabs(a[0]), std::fabs(a[1]), std::fabs(a[2])}); }
static double norm(V3 a) { return std::sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]); }

static double seconds(const builtin_interfaces::msg::dds_::Time_& t) { return t.sec() + t.nanosec() * 1e-9; }
static double seconds(const builtin_interfaces::msg::dds_::Duration_& t) {
  return t.sec() + t.nanosec() * 1e-9;
}
static bool same_stamp(const builtin_interfaces::msg::dds_::Time_& a, const builtin_interfaces::msg::dds_::Time_& b) {
  return a.sec() == b.sec() && a.nanosec() == b.nanosec();
}

static const V3 GRAVITY = {0.0, 0.0, -9.81};

// Largest mismatch between each knot and the exact integration (zero-order hold on the
// wrenches) of the previous one: m, m/s, and angular momentum about the origin per mass.
static double dynamics_residual(const cm::CentroidalTrajectory_& traj, const cm::ContactPlan_& plan) {
  const double m = plan.mass();
  std::map<std::string, V3> centre;
  for (const auto& c : plan.contacts()) centre[c.name()] = v(c.pose().position());
  std::vector<V3> positions;
  for (const auto& n : traj.contact_names()) positions.push_back(centre.at(n));
  double worst = 0.0;
  const auto& knots = traj.knots();
  for (size_t j = 0; j + 1 < knots.size(); ++j) {
    const auto &k0 = knots[j], &k1 = knots[j + 1];
    const double T = seconds(k1.time_from_start()) - seconds(k0.time_from_start());
    const V3 r = v(k0.com()), vel = v(k0.com_velocity());
    const V3 l2 = v(k0.angular_momentum()) + m * cross(r, vel);
    V3 f{0, 0, 0}, tau{0, 0, 0};
    for (size_t i = 0; i < k0.wrenches().size(); ++i) {
      const V3 force = v(k0.wrenches()[i].force());
      f = f + force;
      tau = tau + v(k0.wrenches()[i].torque()) + cross(positions.at(i), force);
    }
    const V3 a = (1.0 / m) * f + GRAVITY;
    const V3 r1 = r + T * vel + (T * T / 2) * a;
    const V3 v1 = vel + T * a;
    const V3 l2_1 = l2 + T * tau + m * cross(T * r + (T * T / 2) * vel + (T * T * T / 6) * a, GRAVITY);
    const V3 got_r = v(k1.com()), got_v = v(k1.com_velocity());
    const V3 got_l2 = v(k1.angular_momentum()) + m * cross(got_r, got_v);
    worst = std::max({worst, max_abs(r1 - got_r), max_abs(v1 - got_v), max_abs(l2_1 - got_l2) / m});
  }
  return worst;
}

static double plan_duration(const cm::ContactPlan_& plan) {
  double d = 0;
  for (const auto& p : plan.phases()) d += p.duration();
  return d;
}

static void check_trajectory(const cm::CentroidalTrajectory_& traj, const cm::ContactPlan_& plan,
                             const cm::CentroidalState_& state, double duration) {
  const std::string tag = "[" + traj.plan_id() + " @ " + fmt("%.3f", seconds(traj.header().stamp())) + "]";
  check(traj.status() == cm::CentroidalTrajectory_Constants::CONVERGED,
        tag + " status CONVERGED (got " + std::to_string(traj.status()) + ": " + traj.message() + ")");
  check(same_stamp(traj.header().stamp(), state.header().stamp()), tag + " header stamp = the state's stamp");
  check(traj.knots().size() >= 2, tag + " has knots (" + std::to_string(traj.knots().size()) + ")");
  const auto& k0 = traj.knots()[0];
  check(seconds(k0.time_from_start()) == 0.0, tag + " knot 0 at time_from_start 0");
  const std::pair<const char*, double> starts[] = {
      {"com", max_abs(v(k0.com()) - v(state.com()))},
      {"com_velocity", max_abs(v(k0.com_velocity()) - v(state.com_velocity()))},
      {"angular_momentum", max_abs(v(k0.angular_momentum()) - v(state.angular_momentum()))},
  };
  for (const auto& [name, err] : starts)
    check(err < 1e-6, tag + " knot 0 " + name + " = the state's (error " + fmt("%.1e", err) + ")");
  const double end = seconds(traj.knots().back().time_from_start());
  check(std::fabs(end - duration) < 1e-6,
        tag + " spans the remaining plan (" + fmt("%.3f", end) + " s vs " + fmt("%.3f", duration) + " s)");
  std::vector<std::string> names;
  for (const auto& c : plan.contacts()) names.push_back(c.name());
  check(traj.contact_names() == names, tag + " contact_names in plan order");
  const double residual = dynamics_residual(traj, plan);
  check(residual < 1e-6, tag + " exact-dynamics residual " + fmt("%.1e", residual) + " < 1e-6");
  check(norm(v(traj.knots().back().com_velocity())) < 1e-5, tag + " ends at rest");
  check(std::isfinite(traj.angular_momentum_cost()) && traj.angular_momentum_cost() >= 0, tag + " cost finite");
}

// --- DDS ---------------------------------------------------------------------------------
static int domain_from_env() {
  const char* d = std::getenv("ROS_DOMAIN_ID");
  return (d && *d) ? std::atoi(d) : 0;
}

static DataWriterQos writer_qos(ReliabilityQosPolicyKind reliability, DurabilityQosPolicyKind durability, int depth) {
  DataWriterQos q = DATAWRITER_QOS_DEFAULT;
  q.reliability().kind = reliability;
  q.durability().kind = durability;
  q.history().kind = KEEP_LAST_HISTORY_QOS;
  q.history().depth = depth;
  // As rmw_fastrtps does for types of unbounded size.
  q.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  return q;
}

static DataReaderQos reader_qos(ReliabilityQosPolicyKind reliability, DurabilityQosPolicyKind durability, int depth) {
  DataReaderQos q = DATAREADER_QOS_DEFAULT;
  q.reliability().kind = reliability;
  q.durability().kind = durability;
  q.history().kind = KEEP_LAST_HISTORY_QOS;
  q.history().depth = depth;
  q.endpoint().history_memory_policy = eprosima::fastrtps::rtps::PREALLOCATED_WITH_REALLOC_MEMORY_MODE;
  return q;
}

struct Participant {
  DomainParticipant* dp = nullptr;
  Publisher* pub = nullptr;
  Subscriber* sub = nullptr;
  std::map<std::string, TypeSupport> types;

  Participant() {
    DomainParticipantQos qos = PARTICIPANT_QOS_DEFAULT;  // default transports: SHM + UDPv4
    qos.name("centroidal_fastdds_peer");
    if (const char* rcvbuf = std::getenv("CENTROIDAL_FASTDDS_RCVBUF")) {
      auto udp = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>();
      udp->receiveBufferSize = static_cast<uint32_t>(std::strtoul(rcvbuf, nullptr, 10));
      qos.transport().use_builtin_transports = false;
      qos.transport().user_transports.push_back(
          std::make_shared<eprosima::fastdds::rtps::SharedMemTransportDescriptor>());
      qos.transport().user_transports.push_back(udp);
    }
    if (const char* enclave = std::getenv("CENTROIDAL_FASTDDS_ENCLAVE")) {
      const std::string dir = std::string("file://") + enclave + "/";  // as rmw_fastrtps: file:// + the path
      auto& props = qos.properties().properties();
      props.emplace_back("dds.sec.auth.plugin", "builtin.PKI-DH");
      props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_ca", dir + "identity_ca.cert.pem");
      props.emplace_back("dds.sec.auth.builtin.PKI-DH.identity_certificate", dir + "cert.pem");
      props.emplace_back("dds.sec.auth.builtin.PKI-DH.private_key", dir + "key.pem");
      props.emplace_back("dds.sec.access.plugin", "builtin.Access-Permissions");
      props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions_ca",
                         dir + "permissions_ca.cert.pem");
      props.emplace_back("dds.sec.access.builtin.Access-Permissions.governance", dir + "governance.p7s");
      props.emplace_back("dds.sec.access.builtin.Access-Permissions.permissions", dir + "permissions.p7s");
      props.emplace_back("dds.sec.crypto.plugin", "builtin.AES-GCM-GMAC");
    }
    dp = DomainParticipantFactory::get_instance()->create_participant(domain_from_env(), qos);
    if (!dp) throw ParticipantRefused();
    // Its GUID prefix (under DDS-Security, derived from the certificate's subject), as
    // RustDDS's log writes one: tests/node_sros2.rs matches the two.
    std::ostringstream prefix;
    for (auto octet : dp->guid().guidPrefix.value) prefix << std::hex << (octet >> 4) << (octet & 15);
    std::cout << "PARTICIPANT " << prefix.str() << std::endl;
    pub = dp->create_publisher(PUBLISHER_QOS_DEFAULT);
    sub = dp->create_subscriber(SUBSCRIBER_QOS_DEFAULT);
  }
  ~Participant() {
    dp->delete_contained_entities();
    DomainParticipantFactory::get_instance()->delete_participant(dp);
  }

  Topic* topic(const std::string& name, TopicDataType* type) {
    TypeSupport ts(type);
    ts.register_type(dp);
    types[ts.get_type_name()] = ts;
    Topic* t = dp->create_topic(name, ts.get_type_name(), TOPIC_QOS_DEFAULT);
    if (!t) throw CheckFailed("cannot create topic " + name);
    return t;
  }
};

static int64_t unix_ns() {
  timespec ts;
  clock_gettime(CLOCK_REALTIME, &ts);
  return int64_t(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

// --- session -------------------------------------------------------------------------
// CENTROIDAL_FASTDDS_PLAN_SUFFIX: appended to the session's plan ids (a test's needle
// for a capture of the wire).
static std::string plan_suffix() {
  const char* s = std::getenv("CENTROIDAL_FASTDDS_PLAN_SUFFIX");
  return s ? s : "";
}

static int session(const std::string& plan_path, const std::string& state_path) {
  const auto scenario_plan = load_cdr<cm::ContactPlan_PubSubType, cm::ContactPlan_>(plan_path);
  const auto scenario_state = load_cdr<cm::CentroidalState_PubSubType, cm::CentroidalState_>(state_path);
  check(!scenario_plan.contacts().empty() && scenario_plan.mass() > 0,
        "decoded the scenario's plan (" + std::to_string(scenario_plan.contacts().size()) + " contacts) from CDR");

  Participant p;
  Topic* plan_topic = p.topic("rt/centroidal/contact_plan", new cm::ContactPlan_PubSubType());
  Topic* state_topic = p.topic("rt/centroidal/state", new cm::CentroidalState_PubSubType());
  Topic* traj_topic = p.topic("rt/centroidal/trajectory", new cm::CentroidalTrajectory_PubSubType());
  Topic* request_topic =
      p.topic("rq/centroidal_planner/set_parametersRequest", new rcls::SetParameters_Request_PubSubType());
  Topic* reply_topic =
      p.topic("rr/centroidal_planner/set_parametersReply", new rcls::SetParameters_Response_PubSubType());

  DataWriter* plan_writer = p.pub->create_datawriter(
      plan_topic, writer_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 1));
  DataWriter* state_writer = p.pub->create_datawriter(
      state_topic, writer_qos(BEST_EFFORT_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 1));
  DataReader* reader = p.sub->create_datareader(
      traj_topic, reader_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 50));
  // rmw_qos_profile_services_default: reliable, volatile, keep last 10.
  DataWriter* request_writer = p.pub->create_datawriter(
      request_topic, writer_qos(RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 10));
  DataReader* reply_reader = p.sub->create_datareader(
      reply_topic, reader_qos(RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 10));
  if (!plan_writer || !state_writer || !reader || !request_writer || !reply_reader)
    throw CheckFailed("cannot create the endpoints");

  auto matched = [&] {
    PublicationMatchedStatus a, b, c;
    SubscriptionMatchedStatus d, e;
    plan_writer->get_publication_matched_status(a);
    state_writer->get_publication_matched_status(b);
    request_writer->get_publication_matched_status(c);
    reader->get_subscription_matched_status(d);
    reply_reader->get_subscription_matched_status(e);
    return a.current_count > 0 && b.current_count > 0 && c.current_count > 0 && d.current_count > 0 &&
           e.current_count > 0;
  };
  const auto match_deadline = Clock::now() + std::chrono::seconds(30);
  while (!matched()) {
    if (Clock::now() > match_deadline)
      throw CheckFailed("the node's readers, writer and parameter service were not matched within 30 s");
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  check(true, "matched the node's plan and state readers, its trajectory writer and its set_parameters service");

  // Takes trajectories until one satisfies `want`, writing `republish` every 0.2 s
  // meanwhile (a best-effort state sent before the node's reader matched is lost, as
  // from a real estimator, which simply keeps publishing).
  auto wait_for = [&](std::function<bool(const cm::CentroidalTrajectory_&)> want, const std::string& what,
                      cm::CentroidalState_* republish) {
    const auto end = Clock::now() + std::chrono::seconds(60);
    auto next_write = Clock::now();
    while (Clock::now() < end) {
      if (republish && Clock::now() >= next_write) {
        state_writer->write(republish);
        next_write = Clock::now() + std::chrono::milliseconds(200);
      }
      cm::CentroidalTrajectory_ t;
      SampleInfo info;
      while (reader->take_next_sample(&t, &info) == ReturnCode_t::RETCODE_OK) {
        if (info.valid_data && want(t)) return t;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    throw CheckFailed("no trajectory " + what + " within 60 s");
  };

  // SetParameters through rmw_fastrtps' mapping; retried until answered (a request
  // sent before the node's reader matched our writer is lost).
  auto set_parameter = [&](const std::string& name, double value) -> std::pair<bool, std::string> {
    rcls::SetParameters_Request_ request;
    rcl::Parameter_ parameter;
    parameter.name(name);
    parameter.value().type(3);  // rcl_interfaces/ParameterType PARAMETER_DOUBLE
    parameter.value().double_value(value);
    request.parameters().push_back(parameter);
    const auto end = Clock::now() + std::chrono::seconds(30);
    while (Clock::now() < end) {
      WriteParams wparams;
      wparams.related_sample_identity().writer_guid(reply_reader->guid());
      wparams.related_sample_identity().sequence_number(SequenceNumber_t::unknown());
      if (!request_writer->write(&request, wparams)) throw CheckFailed("cannot write the SetParameters request");
      const SampleIdentity id = wparams.sample_identity();
      const auto sent = Clock::now();
      while (Clock::now() - sent < std::chrono::seconds(1)) {
        rcls::SetParameters_Response_ response;
        SampleInfo info;
        while (reply_reader->take_next_sample(&response, &info) == ReturnCode_t::RETCODE_OK) {
          const auto& related = info.related_sample_identity;
          const bool ours = related.writer_guid() == reply_reader->guid() ||
                            related.writer_guid() == request_writer->guid();
          if (info.valid_data && ours && related.sequence_number() == id.sequence_number()) {
            if (response.results().size() != 1) throw CheckFailed("SetParameters: not one result");
            return {response.results()[0].successful(), response.results()[0].reason()};
          }
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
    }
    throw CheckFailed("no SetParameters reply within 30 s");
  };

  const double duration = plan_duration(scenario_plan);
  const double t0 = 1000.25;
  auto state_at = [&](double stamp) {
    cm::CentroidalState_ s = scenario_state;
    s.header().stamp().sec(int32_t(std::floor(stamp)));
    s.header().stamp().nanosec(uint32_t(std::llround((stamp - std::floor(stamp)) * 1e9)));
    s.header().frame_id("world");
    return s;
  };

  // 1. A plan, then a state (best effort): solved from the state.
  cm::ContactPlan_ good = scenario_plan;
  good.plan_id("fastdds_peer_good_1" + plan_suffix());
  plan_writer->write(&good);
  cm::CentroidalState_ state = state_at(t0);
  auto traj = wait_for([&](const auto& t) { return t.plan_id() == good.plan_id(); }, "for the first plan", &state);
  check_trajectory(traj, good, state, duration);

  // 2. A later state replans over what remains of the plan, from that state.
  cm::CentroidalState_ later = state_at(t0 + 0.3);
  const auto& k15 = traj.knots().at(15);  // where the plan said the CoM would be at 0.3 s
  later.com(k15.com());
  later.com_velocity(k15.com_velocity());
  later.angular_momentum(k15.angular_momentum());
  auto replanned = wait_for(
      [&](const auto& t) { return t.plan_id() == good.plan_id() && same_stamp(t.header().stamp(), later.header().stamp()); },
      "replanned from the later state", &later);
  check_trajectory(replanned, good, later, duration - 0.3);

  // 3. An invalid plan: INVALID_PLAN naming the field.
  cm::ContactPlan_ bad = scenario_plan;
  bad.plan_id("fastdds_peer_invalid" + plan_suffix());
  bad.contacts().at(1).friction_coefficient(0.0);
  plan_writer->write(&bad);
  auto answer = wait_for([&](const auto& t) { return t.plan_id() == bad.plan_id(); }, "for the invalid plan", nullptr);
  check(answer.status() == cm::CentroidalTrajectory_Constants::INVALID_PLAN,
        "invalid plan -> INVALID_PLAN (got " + std::to_string(answer.status()) + ")");
  check(answer.message().find("plan.contacts[1].friction_coefficient") != std::string::npos,
        "the message names the field: '" + answer.message() + "'");
  check(answer.knots().empty(), "INVALID_PLAN carries no knots");

  // 4. SetParameters, as `ros2 param set /centroidal_planner time_step ...` sends it on
  //    rmw_fastrtps.
  auto [ok, reason] = set_parameter("time_step", -1.0);
  check(!ok && reason.find("time_step") != std::string::npos,
        "SetParameters time_step -1 refused with the reason: '" + reason + "'");
  std::tie(ok, reason) = set_parameter("time_step", 0.05);
  check(ok, "SetParameters time_step 0.05 accepted" + (reason.empty() ? std::string() : " ('" + reason + "')"));

  // 5. A good plan again, solved from the latest state, at the new knot spacing.
  cm::ContactPlan_ good2 = scenario_plan;
  good2.plan_id("fastdds_peer_good_2" + plan_suffix());
  plan_writer->write(&good2);
  auto traj2 = wait_for([&](const auto& t) { return t.plan_id() == good2.plan_id(); }, "for the second good plan", nullptr);
  check_trajectory(traj2, good2, later, duration);
  const auto& k = traj2.knots();
  const double spacing = seconds(k[1].time_from_start()) - seconds(k[0].time_from_start());
  check(std::fabs(spacing - 0.05) < 1e-9, "knots 0.05 s apart after SetParameters (got " + fmt("%.4f", spacing) + ")");
  std::cout << "PASS" << std::endl;
  return 0;
}

// --- probe (security tests) ------------------------------------------------------------
static int probe(const std::string& plan_path, const std::string& state_path, const std::string& plan_id,
                 double seconds_limit, double time_step) {
  auto plan = load_cdr<cm::ContactPlan_PubSubType, cm::ContactPlan_>(plan_path);
  auto state = load_cdr<cm::CentroidalState_PubSubType, cm::CentroidalState_>(state_path);
  plan.plan_id(plan_id);
  std::optional<Participant> p;
  try {
    p.emplace();
  } catch (const ParticipantRefused&) {
    std::cout << "PROBE participant refused" << std::endl;
    return 0;
  }
  auto topic = [&](const std::string& name, TopicDataType* type) -> Topic* {
    Topic* t = nullptr;
    try {
      t = p->topic(name, type);
    } catch (const CheckFailed&) {
    }
    return t;
  };
  auto writer = [&](const char* name, Topic* t, DataWriterQos q) -> DataWriter* {
    DataWriter* w = t ? p->pub->create_datawriter(t, q) : nullptr;
    if (!w) std::cout << "ENDPOINT " << name << " refused" << std::endl;
    return w;
  };
  auto reader = [&](const char* name, Topic* t, DataReaderQos q) -> DataReader* {
    DataReader* r = t ? p->sub->create_datareader(t, q) : nullptr;
    if (!r) std::cout << "ENDPOINT " << name << " refused" << std::endl;
    return r;
  };
  DataWriter* plan_writer = writer("plan_writer", topic("rt/centroidal/contact_plan", new cm::ContactPlan_PubSubType()),
                                   writer_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 1));
  DataWriter* state_writer = writer("state_writer", topic("rt/centroidal/state", new cm::CentroidalState_PubSubType()),
                                    writer_qos(BEST_EFFORT_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 1));
  DataReader* traj_reader =
      reader("trajectory_reader", topic("rt/centroidal/trajectory", new cm::CentroidalTrajectory_PubSubType()),
             reader_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 50));
  DataWriter* request_writer =
      writer("request_writer",
             topic("rq/centroidal_planner/set_parametersRequest", new rcls::SetParameters_Request_PubSubType()),
             writer_qos(RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 10));
  DataReader* reply_reader =
      reader("reply_reader",
             topic("rr/centroidal_planner/set_parametersReply", new rcls::SetParameters_Response_PubSubType()),
             reader_qos(RELIABLE_RELIABILITY_QOS, VOLATILE_DURABILITY_QOS, 10));

  if (plan_writer) plan_writer->write(&plan);
  rcls::SetParameters_Request_ request;
  rcl::Parameter_ parameter;
  parameter.name("time_step");
  parameter.value().type(3);  // PARAMETER_DOUBLE
  parameter.value().double_value(time_step);
  request.parameters().push_back(parameter);

  bool trajectory = false;
  std::string parameter_outcome = "none";
  std::vector<SequenceNumber_t> requests;
  const auto end = Clock::now() + std::chrono::milliseconds(int64_t(seconds_limit * 1000));
  auto next_state = Clock::now(), next_request = Clock::now();
  while (Clock::now() < end) {
    if (state_writer && Clock::now() >= next_state) {
      state_writer->write(&state);
      next_state = Clock::now() + std::chrono::milliseconds(200);
    }
    if (request_writer && reply_reader && parameter_outcome == "none" && Clock::now() >= next_request) {
      WriteParams wparams;
      wparams.related_sample_identity().writer_guid(reply_reader->guid());
      wparams.related_sample_identity().sequence_number(SequenceNumber_t::unknown());
      if (request_writer->write(&request, wparams)) requests.push_back(wparams.sample_identity().sequence_number());
      next_request = Clock::now() + std::chrono::seconds(1);
    }
    if (traj_reader) {
      cm::CentroidalTrajectory_ t;
      SampleInfo info;
      while (traj_reader->take_next_sample(&t, &info) == ReturnCode_t::RETCODE_OK)
        trajectory |= info.valid_data && t.plan_id() == plan_id;
    }
    if (reply_reader) {
      rcls::SetParameters_Response_ response;
      SampleInfo info;
      while (reply_reader->take_next_sample(&response, &info) == ReturnCode_t::RETCODE_OK) {
        const auto& related = info.related_sample_identity;
        const bool ours = related.writer_guid() == reply_reader->guid() ||
                          (request_writer && related.writer_guid() == request_writer->guid());
        if (info.valid_data && ours && response.results().size() == 1)
          parameter_outcome = response.results()[0].successful() ? "set" : "refused";
      }
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  int matched = 0;
  for (DataWriter* w : {plan_writer, state_writer, request_writer}) {
    PublicationMatchedStatus s;
    if (w && w->get_publication_matched_status(s) == ReturnCode_t::RETCODE_OK) matched += s.current_count > 0;
  }
  for (DataReader* r : {traj_reader, reply_reader}) {
    SubscriptionMatchedStatus s;
    if (r && r->get_subscription_matched_status(s) == ReturnCode_t::RETCODE_OK) matched += s.current_count > 0;
  }
  std::cout << "PROBE matched=" << matched << " trajectory=" << trajectory << " parameter=" << parameter_outcome
            << std::endl;
  return 0;
}

// --- listen / talk, listen-raw / talk-raw -----------------------------------------------
// The reader side's listener prints "MATCHED n" when the number of matched writers
// changes; CENTROIDAL_LISTEN_DUMP is where the samples are written back.
struct PrintingListener : DataReaderListener {
  std::mutex out;
  std::string dump_dir = std::getenv("CENTROIDAL_LISTEN_DUMP") ? std::getenv("CENTROIDAL_LISTEN_DUMP") : "";
  void on_subscription_matched(DataReader*, const SubscriptionMatchedStatus& s) override {
    std::lock_guard<std::mutex> lock(out);
    std::cout << "MATCHED " << s.current_count << std::endl;
  }
};

// Subscribes to `topic_name` (of `type`) with the node's QoS (a history 10 deep),
// handing the samples to `listener`, until the standard input closes.
static int listen_on(const std::string& topic_name, TopicDataType* type, PrintingListener& listener) {
  Participant p;
  Topic* topic = p.topic(topic_name, type);
  DataReader* reader = p.sub->create_datareader(
      topic, reader_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS, 10), &listener);
  if (!reader) throw CheckFailed("cannot create the reader on " + topic_name);
  std::string line;
  while (std::getline(std::cin, line)) {
  }
  reader->set_listener(nullptr);
  return 0;
}

// Publishes `samples` on `topic_name` (of `type`) with the node's QoS but a history as
// deep as the samples, once a reader matched (within 60 s): prints "MATCHED n", then
// "SENT <what sent(sample, n) says>" for the n-th, and stays (its writer serving
// repairs and late joiners) until the standard input closes.
template <class T>
static int talk_samples(const std::string& topic_name, TopicDataType* type, std::vector<T>& samples,
                        const std::function<std::string(T&, size_t)>& sent) {
  Participant p;
  Topic* topic = p.topic(topic_name, type);
  DataWriterQos q = writer_qos(RELIABLE_RELIABILITY_QOS, TRANSIENT_LOCAL_DURABILITY_QOS,
                               static_cast<int>(samples.size()));
  DataWriter* writer = p.pub->create_datawriter(topic, q);
  if (!writer) throw CheckFailed("cannot create the writer on " + topic_name);
  const auto deadline = Clock::now() + std::chrono::seconds(60);
  PublicationMatchedStatus status;
  while (writer->get_publication_matched_status(status) == ReturnCode_t::RETCODE_OK && status.current_count == 0) {
    if (Clock::now() > deadline) throw CheckFailed("no reader of " + topic_name + " matched within 60 s");
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  std::cout << "MATCHED " << status.current_count << std::endl;
  for (size_t i = 0; i < samples.size(); ++i) {
    if (!writer->write(&samples[i])) throw CheckFailed("cannot write sample " + std::to_string(i));
    std::cout << "SENT " << sent(samples[i], i) << std::endl;
  }
  std::string line;
  while (std::getline(std::cin, line)) {
  }
  return 0;
}

struct ListenReader : PrintingListener {
  void on_data_available(DataReader* reader) override {
    const int64_t now = unix_ns();  // before the sample is decoded: transport only
    cm::CentroidalTrajectory_ t;
    SampleInfo info;
    while (reader->take_next_sample(&t, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      if (!dump_dir.empty()) dump(t);
      std::lock_guard<std::mutex> lock(out);
      std::cout << "RECV " << t.plan_id() << " " << now << " " << t.knots().size() << std::endl;
    }
  }
  // The sample as this reader decoded it, serialized again by the generated type, for
  // tests/node_fastdds.rs to compare with what was sent; written before RECV is printed.
  void dump(cm::CentroidalTrajectory_& t) {
    cm::CentroidalTrajectory_PubSubType type;
    eprosima::fastrtps::rtps::SerializedPayload_t payload(type.getSerializedSizeProvider(&t)());
    if (!type.serialize(&t, &payload)) throw CheckFailed("cannot serialize " + t.plan_id());
    std::ofstream f(dump_dir + "/" + t.plan_id() + ".cdr", std::ios::binary);
    f.write(reinterpret_cast<const char*>(payload.data), payload.length);
    if (!f) throw CheckFailed("cannot write the sample to " + dump_dir);
  }
};

static int listen() {
  ListenReader listener;
  return listen_on("rt/centroidal/trajectory", new cm::CentroidalTrajectory_PubSubType(), listener);
}

template <class PubSubType, class T>
static int talk_files(const std::string& topic_name, const std::vector<std::string>& files) {
  std::vector<T> samples;
  for (const auto& f : files) samples.push_back(load_cdr<PubSubType, T>(f));
  return talk_samples<T>(topic_name, new PubSubType(), samples, [](T& sample, size_t) {
    PubSubType type;
    return sample.plan_id() + " " + std::to_string(type.getSerializedSizeProvider(&sample)());
  });
}

static int talk(const std::string& kind, const std::vector<std::string>& files) {
  if (kind == "trajectory")
    return talk_files<cm::CentroidalTrajectory_PubSubType, cm::CentroidalTrajectory_>("rt/centroidal/trajectory",
                                                                                      files);
  if (kind == "plan")
    return talk_files<cm::ContactPlan_PubSubType, cm::ContactPlan_>("rt/centroidal/contact_plan", files);
  throw CheckFailed("talk: unknown kind " + kind);
}

// A sample of any type as its serialized payload, copied in and out unchanged.
struct RawSample {
  std::vector<unsigned char> bytes;
};

struct RawType : TopicDataType {
  explicit RawType(const std::string& name) {
    setName(name.c_str());
    m_typeSize = 4 * 1024 * 1024;  // the largest sample the tests send, with room
    m_isGetKeyDefined = false;
    auto_fill_type_object(false);
    auto_fill_type_information(false);
  }
  bool serialize(void* data, eprosima::fastrtps::rtps::SerializedPayload_t* payload) override {
    const auto& b = static_cast<RawSample*>(data)->bytes;
    if (payload->max_size < b.size()) payload->reserve(static_cast<uint32_t>(b.size()));
    std::copy(b.begin(), b.end(), payload->data);
    payload->length = static_cast<uint32_t>(b.size());
    payload->encapsulation = b.size() > 1 && b[1] == 1 ? CDR_LE : CDR_BE;
    return true;
  }
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    static_cast<RawSample*>(data)->bytes.assign(payload->data, payload->data + payload->length);
    return true;
  }
  std::function<uint32_t()> getSerializedSizeProvider(void* data) override {
    return [data]() { return static_cast<uint32_t>(static_cast<RawSample*>(data)->bytes.size()); };
  }
  void* createData() override { return new RawSample(); }
  void deleteData(void* data) override { delete static_cast<RawSample*>(data); }
  bool getKey(void*, eprosima::fastrtps::rtps::InstanceHandle_t*, bool) override { return false; }
};

struct RawListenReader : PrintingListener {
  int n = 0;
  void on_data_available(DataReader* reader) override {
    RawSample s;
    SampleInfo info;
    while (reader->take_next_sample(&s, &info) == ReturnCode_t::RETCODE_OK) {
      if (!info.valid_data) continue;
      std::lock_guard<std::mutex> lock(out);
      if (!dump_dir.empty()) {
        std::ofstream f(dump_dir + "/" + std::to_string(n) + ".cdr", std::ios::binary);
        f.write(reinterpret_cast<const char*>(s.bytes.data()), static_cast<std::streamsize>(s.bytes.size()));
        if (!f) throw CheckFailed("cannot write the sample to " + dump_dir);
      }
      std::cout << "RECV " << n++ << " " << s.bytes.size() << std::endl;
    }
  }
};

static int listen_raw(const std::string& topic_name, const std::string& type_name) {
  RawListenReader listener;
  return listen_on(topic_name, new RawType(type_name), listener);
}

static int talk_raw(const std::string& topic_name, const std::string& type_name,
                    const std::vector<std::string>& files) {
  std::vector<RawSample> samples;
  for (const auto& path : files) {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw CheckFailed("cannot read " + path);
    samples.push_back({std::vector<unsigned char>((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>())});
  }
  return talk_samples<RawSample>(topic_name, new RawType(type_name), samples, [](RawSample& sample, size_t i) {
    return std::to_string(i) + " " + std::to_string(sample.bytes.size());
  });
}

int main(int argc, char** argv) {
  // Fast DDS logs from a thread of its own, to stdout by default, a piece at a time: an
  // error it logs as it refuses an endpoint landed inside the "ENDPOINT <name> refused"
  // line being printed for that refusal, and the tests, which read stdout line by line,
  // missed the line. Its log goes to stderr instead, every kind of message.
  {
    auto log = std::make_unique<StdoutErrConsumer>();
    log->stderr_threshold(Log::Kind::Info);
    Log::ClearConsumers();
    Log::RegisterConsumer(std::move(log));
  }
  try {
    const std::string mode = argc > 1 ? argv[1] : "";
    if (mode == "session" && argc == 4) return session(argv[2], argv[3]);
    if (mode == "listen" && argc == 2) return listen();
    if (mode == "listen-raw" && argc == 4) return listen_raw(argv[2], argv[3]);
    if (mode == "talk-raw" && argc >= 5)
      return talk_raw(argv[2], argv[3], std::vector<std::string>(argv + 4, argv + argc));
    if (mode == "talk" && argc >= 4) return talk(argv[2], std::vector<std::string>(argv + 3, argv + argc));
    if (mode == "probe" && argc == 7) return probe(argv[2], argv[3], argv[4], std::atof(argv[5]), std::atof(argv[6]));
    std::cerr << "usage: " << argv[0]
              << " session PLAN.cdr STATE.cdr | listen | probe PLAN.cdr STATE.cdr PLAN_ID SECONDS TIME_STEP"
                 " | talk trajectory|plan FILE.cdr... | listen-raw TOPIC TYPE | talk-raw TOPIC TYPE FILE.cdr..."
              << std::endl;
    return 2;
  } catch (const CheckFailed& e) {
    std::cout << "FAIL: " << e.what() << std::endl;
    return 1;
  } catch (const ParticipantRefused& e) {
    std::cout << "FAIL: " << e.what() << std::endl;
    return 1;
  }
}
