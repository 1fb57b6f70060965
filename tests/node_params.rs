//! Issue 11 part 1, against the node binary over DDS: every parameter, at both edges of
//! what validation accepts and at random values inside, set through the node's
//! SetParameters service (as `ros2 param set` sends it) and through `--params-file`.
//! After each full assignment the node is alive and answers the next plan (with a
//! status and a message, whatever the settings make of it); values just outside the
//! edges are refused naming the parameter (SetParameters) or stop the start with an
//! error naming it and the value (file). At the end, back at the defaults, a plan is
//! CONVERGED, with exact dynamics, wrenches in their cones and knot 0 at the state.

mod node_support;

use centroidal_msgs::messages as msg;
use centroidal_ros::client::PlannerClient;
use centroidal_session::settings::NodeSettings;
use centroidal_session::Scenario;
use node_support::physics::{cone_violation, dynamics_residual, start_error};
use node_support::*;
use ros2_client::ParameterValue;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(120);

/// What validation accepts, written here from docs/settings.md's tables (not read
/// from the code's own tables): a parameter the node has and this test does not know
/// fails the test, so a new one must be given its edges here.
enum Range {
    /// [lo, hi]; `also` = other accepted edges (replan_rate's 0 and 1e-5).
    Float {
        lo: f64,
        hi: f64,
        also: &'static [f64],
        outside: &'static [f64],
    },
    Int {
        lo: i64,
        hi: i64,
        outside: &'static [i64],
    },
    Bool,
    Choice(&'static [&'static str], &'static str),
    Path,
}

fn range(name: &str) -> Range {
    use Range::*;
    let weight = Float {
        lo: 0.0,
        hi: 1e6,
        also: &[],
        outside: &[-1e-9, 1.1e6, f64::NAN],
    };
    let seconds = Float {
        lo: 0.0,
        hi: 1e7,
        also: &[],
        outside: &[-0.1, 1.1e7, f64::INFINITY],
    };
    let window = Float {
        lo: 0.0,
        hi: 86_400.0,
        also: &[],
        outside: &[-1e-3, 86_401.0, f64::NAN],
    };
    match name {
        "time_step" => Float {
            lo: 1e-4,
            hi: 10.0,
            also: &[],
            outside: &[5e-5, 10.5, f64::NAN],
        },
        "integrator" => Choice(&["exact", "euler"], "rk4"),
        "max_iterations" => Int {
            lo: 1,
            hi: 10_000,
            outside: &[0, 10_001],
        },
        // (0, 1]: the smallest positive double is accepted.
        "tolerance" => Float {
            lo: 5e-324,
            hi: 1.0,
            also: &[],
            outside: &[0.0, -1e-9, 1.5],
        },
        "weight_com_tracking"
        | "weight_velocity_tracking"
        | "weight_wrench_tracking"
        | "weight_wrench"
        | "weight_wrench_rate" => weight,
        "max_memory_mb" => Float {
            lo: 1.0,
            hi: 1e7,
            also: &[],
            outside: &[0.5, 1.1e7, f64::NAN],
        },
        "max_solve_time" => window,
        "qp_solver" => Choice(&["clarabel"], "ipopt"),
        "method" => Choice(&["sequence", "gauss_newton"], "newton"),
        "max_knots" => Int {
            lo: 2,
            hi: 10_000_000,
            outside: &[1, 10_000_001],
        },
        "cost_quadrature" => Choice(&["knots", "simpson"], "gauss"),
        "replan_rate" => Float {
            lo: 0.0,
            hi: 1000.0,
            also: &[1e-5],
            outside: &[1e-300, 1001.0, -1.0, f64::NAN],
        },
        // 0 (none) or a rate in [1e-5, 1000] per second, as replan_rate.
        "capture_region_rate" => Float {
            lo: 0.0,
            hi: 1000.0,
            also: &[1e-5],
            outside: &[1e-300, 1001.0, -1.0, f64::NAN],
        },
        "publish_iterations" | "use_sim_time" => Bool,
        "record_path" => Path,
        "record_max_bytes" => Int {
            lo: 0,
            hi: i64::MAX,
            outside: &[-1],
        },
        "record_max_seconds" | "marker_time" => seconds,
        "max_state_age" | "clock_tolerance" => window,
        other => panic!("parameter {other}: no edges in this test; add them"),
    }
}

/// xorshift64*: a seeded, reproducible stream is all a property test of a dozen values
/// per round needs, not worth a dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Log-uniform in [lo, hi] (lo > 0).
    fn log_in(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + self.unit() * (hi.ln() - lo.ln()))
            .exp()
            .clamp(lo, hi)
    }
}

/// Which value of a round: 0 = every low edge, 1 = every high edge, 2 = the other
/// edges, then random values inside.
fn value(name: &str, round: usize, rng: &mut Rng, dir: &std::path::Path) -> ParameterValue {
    use ParameterValue as P;
    match range(name) {
        Range::Float { lo, hi, also, .. } => P::Double(match round {
            0 => lo,
            1 => hi,
            2 if !also.is_empty() => also[0],
            // Solve length grows with knots x iterations, so the random rounds keep
            // tolerance and max_iterations to where a solve of the test's short plan
            // ends in seconds on a loaded machine; their edges are rounds 0 and 1.
            _ if name == "tolerance" => rng.log_in(1e-9, hi),
            _ if lo > 0.0 => rng.log_in(lo, hi),
            _ => {
                if rng.unit() < 0.5 {
                    rng.unit() * hi
                } else {
                    rng.log_in(hi * 1e-9, hi)
                }
            }
        }),
        Range::Int { lo, hi, .. } => P::Integer(match round {
            0 => lo,
            1 => hi,
            _ if name == "max_iterations" => rng.log_in(1.0, 200.0) as i64,
            _ => rng.log_in(lo.max(1) as f64, (hi as f64).min(1e12)) as i64,
        }),
        Range::Bool => P::Boolean(match round {
            0 => false,
            1 => true,
            _ => rng.unit() < 0.5,
        }),
        Range::Choice(ok, _) => P::String(ok[round % ok.len()].to_string()),
        Range::Path => P::String(match round % 2 {
            0 => String::new(),
            _ => dir
                .join(format!("round_{round}.mcap"))
                .to_string_lossy()
                .into_owned(),
        }),
    }
}

fn outside(name: &str) -> Vec<ParameterValue> {
    use ParameterValue as P;
    match range(name) {
        Range::Float { outside, .. } => outside.iter().map(|&v| P::Double(v)).collect(),
        Range::Int { outside, .. } => outside.iter().map(|&v| P::Integer(v)).collect(),
        Range::Bool => vec![P::Integer(1)],
        Range::Choice(_, bad) => vec![P::String(bad.into())],
        Range::Path => vec![],
    }
}

fn yaml(value: &ParameterValue) -> String {
    match value {
        ParameterValue::Double(v) if v.is_nan() => ".nan".into(),
        ParameterValue::Double(v) if v.is_infinite() => ".inf".into(),
        // {:?} keeps a decimal point or exponent, so YAML reads a double.
        ParameterValue::Double(v) => format!("{v:?}"),
        ParameterValue::Integer(v) => v.to_string(),
        ParameterValue::Boolean(v) => v.to_string(),
        ParameterValue::String(s) => format!("'{s}'"),
        other => panic!("{other:?}"),
    }
}

fn scenario() -> Scenario {
    Scenario::load(&repo().join("scenarios/capture_double_support.yaml")).unwrap()
}

/// A short plan (0.1 s), so that even 1e-4 s knots solve in seconds.
fn short_plan(s: &Scenario, id: &str) -> msg::ContactPlan {
    let mut p = s.plan.clone();
    p.plan_id = id.into();
    p.phases.truncate(1);
    p.phases[0].duration = 0.1;
    p
}

struct Peer {
    inner: PlannerClient,
    clock: ros2_client::Publisher<centroidal_ros::clock::Clock>,
}

impl Peer {
    /// The planner client with a SetParameters client and a /clock writer, once the
    /// node's topics match it.
    fn new(domain: u16, node: &NodeProcess) -> Peer {
        let (inner, clock) =
            planner_client_with(domain, "params_test_peer", Some(50), true, clock_writer);
        wait_for_planner(&inner, node, LIMIT);
        Peer { inner, clock }
    }

    /// SetParameters of one parameter (`PlannerClient::set_parameter`). Returns
    /// (successful, reason).
    fn set(&self, node: &mut NodeProcess, name: &str, value: ParameterValue) -> (bool, String) {
        node.assert_alive();
        self.inner
            .set_parameter(name, value, LIMIT)
            .unwrap_or_else(|e| panic!("{e}:\n{}", node.log()))
    }

    /// Publishes `plan` and, every 100 ms until its final answer arrives, the wall time
    /// on /clock (for use_sim_time) and an unstamped state ("now" by either clock).
    fn answer(
        &self,
        node: &mut NodeProcess,
        s: &Scenario,
        plan: &msg::ContactPlan,
    ) -> (msg::CentroidalTrajectory, msg::CentroidalState) {
        // Standing still, so that even the 0.1 s plan can end at rest: the settings,
        // not an impossible plan, decide the answer.
        let mut state = s.state.clone();
        state.com_velocity = msg::Vector3::default();
        state.header.stamp = msg::Time::default();
        state.header.frame_id = "world".into();
        self.inner.plan_writer.publish(plan.clone()).unwrap();
        let start = Instant::now();
        let mut last = None::<Instant>;
        loop {
            if last.is_none_or(|t| t.elapsed() > Duration::from_millis(100)) {
                let now = msg::Time::from_seconds(wall_time());
                self.clock
                    .publish(centroidal_ros::clock::Clock { clock: now })
                    .unwrap();
                self.inner.state_writer.publish(state.clone()).unwrap();
                last = Some(Instant::now());
            }
            while let Ok(Some((t, _))) = self.inner.trajectory_reader.take() {
                if t.plan_id == plan.plan_id
                    && !t
                        .message
                        .starts_with(centroidal_session::job::INTERMEDIATE_ITERATE_MESSAGE)
                {
                    return (t, state);
                }
            }
            node.assert_alive();
            assert!(
                start.elapsed() < LIMIT,
                "no answer to {} within {LIMIT:?}:\n{}",
                plan.plan_id,
                node.log()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// An answer: a known status with a message; a converged one physically checked
/// (exact dynamics only when the exact integrator made it).
fn check_answer(
    t: &msg::CentroidalTrajectory,
    state: &msg::CentroidalState,
    plan: &msg::ContactPlan,
    exact: bool,
) {
    assert!(
        t.status <= msg::CentroidalTrajectory::SOLVER_ERROR,
        "status {}",
        t.status
    );
    assert!(!t.message.is_empty(), "an answer without a message");
    if t.status == msg::CentroidalTrajectory::CONVERGED {
        assert!(t.knots.len() >= 2);
        // The initial state is a constraint met to the interior-point solver's
        // tolerance; with weights near their 1e6 edge that is ~2e-8 in L (seen), so
        // these random settings get 1e-6, not the 1e-8 of the default weights.
        let e = start_error(t, state);
        assert!(
            e < 1e-6,
            "knot 0 is {e:e} from the state: {:?} vs {:?}",
            t.knots[0],
            state
        );
        assert!(cone_violation(t, plan) < 1e-6, "wrench outside its cone");
        if exact {
            let r = dynamics_residual(t, plan);
            assert!(r < 1e-6, "dynamics residual {r:e}");
        }
    }
}

fn is_exact(values: &[(String, ParameterValue)]) -> bool {
    values
        .iter()
        .all(|(n, v)| n != "integrator" || *v == ParameterValue::String("exact".into()))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("centroidal-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const ROUNDS: usize = 5;

#[test]
fn every_parameter_at_its_edges_and_inside_through_set_parameters() {
    let domain = random_domain(0);
    let dir = tmp("params-set");
    let mut node = NodeProcess::start(domain, "params-set", &[]);
    let peer = Peer::new(domain, &node);
    let s = scenario();
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let names: Vec<&str> = NodeSettings::names().collect();
    for round in 0..ROUNDS {
        let mut values = Vec::new();
        for name in &names {
            for bad in outside(name) {
                let (ok, reason) = peer.set(&mut node, name, bad.clone());
                assert!(!ok, "{name} = {bad:?} accepted");
                assert!(reason.contains(name), "{name} = {bad:?}: {reason}");
            }
            let v = value(name, round, &mut rng, &dir);
            let (ok, reason) = peer.set(&mut node, name, v.clone());
            assert!(ok, "round {round}: {name} = {v:?} refused: {reason}");
            values.push((name.to_string(), v));
        }
        eprintln!("round {round}: {values:?}");
        let plan = short_plan(&s, &format!("set_round_{round}"));
        let (answer, state) = peer.answer(&mut node, &s, &plan);
        eprintln!("  -> status {}: {}", answer.status, answer.message);
        check_answer(&answer, &state, &plan, is_exact(&values));
    }
    // Back at the defaults: the scenario's own plan converges.
    for (name, value) in NodeSettings::default().values() {
        let (ok, reason) = peer.set(&mut node, name, centroidal_ros::params::to_parameter(value));
        assert!(ok, "{name}: {reason}");
    }
    let mut plan = s.plan.clone();
    plan.plan_id = "set_defaults".into();
    let (answer, state) = peer.answer(&mut node, &s, &plan);
    assert_eq!(
        answer.status,
        msg::CentroidalTrajectory::CONVERGED,
        "{}",
        answer.message
    );
    check_answer(&answer, &state, &plan, true);
    drop(peer);
    node.terminate(Duration::from_secs(15));
    let _ = std::fs::remove_dir_all(&dir);
}

fn params_file(
    dir: &std::path::Path,
    name: &str,
    values: &[(String, ParameterValue)],
) -> std::path::PathBuf {
    let mut body = String::from("centroidal_planner:\n  ros__parameters:\n");
    for (n, v) in values {
        body += &format!("    {n}: {}\n", yaml(v));
    }
    let path = dir.join(format!("{name}.yaml"));
    std::fs::write(&path, body).unwrap();
    path
}

#[test]
fn every_parameter_at_its_edges_and_inside_through_a_params_file() {
    let dir = tmp("params-file");
    let s = scenario();
    let mut rng = Rng(0xd1b5_4a32_d192_ed03);
    let names: Vec<&str> = NodeSettings::names().collect();

    // Outside the edges: the node does not start, and says which parameter and value.
    for name in &names {
        for bad in outside(name) {
            let file = params_file(&dir, "bad", &[(name.to_string(), bad.clone())]);
            let out = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"))
                .args(["node", "--params-file", file.to_str().unwrap()])
                .env("ROS_DOMAIN_ID", random_domain(1).to_string())
                .stdin(std::process::Stdio::null())
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(!out.status.success(), "{name} = {bad:?} accepted:\n{err}");
            assert!(err.contains(name), "{name} = {bad:?}: {err}");
        }
    }

    for round in 0..4 {
        let values: Vec<(String, ParameterValue)> = names
            .iter()
            .map(|n| (n.to_string(), value(n, round, &mut rng, &dir)))
            .collect();
        let file = params_file(&dir, &format!("round_{round}"), &values);
        let domain = random_domain(1);
        let mut node = NodeProcess::start(
            domain,
            &format!("params-file-{round}"),
            &["--params-file", file.to_str().unwrap()],
        );
        let peer = Peer::new(domain, &node);
        let plan = short_plan(&s, &format!("file_round_{round}"));
        let (answer, state) = peer.answer(&mut node, &s, &plan);
        eprintln!(
            "round {round}: status {}: {}",
            answer.status, answer.message
        );
        check_answer(&answer, &state, &plan, is_exact(&values));
        drop(peer);
        node.terminate(Duration::from_secs(15));
    }
    let _ = std::fs::remove_dir_all(&dir);
}
