//! The `centroidal` command line: thin wrappers over the library.

pub mod capture_commands;
pub mod capture_plot;
pub mod commands;
pub mod node_commands;
pub mod plot;
pub mod record_commands;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// Exit codes: 0 success (for `plan`: CONVERGED or ITERATION_LIMIT), 1 the plan is
/// INFEASIBLE or the solver failed, 2 bad input (INVALID_PLAN, unreadable file, bad
/// setting, usage).
pub const EXIT_OK: i32 = 0;
pub const EXIT_NO_PLAN: i32 = 1;
pub const EXIT_BAD_INPUT: i32 = 2;

#[derive(Parser, Debug)]
#[command(
    name = "centroidal",
    version,
    about = "Centroidal motion planner (Garcia, Griffin, Pratt): P1 capturability and the P6 QP sequence"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Solve P6 for a scenario and show each iteration as it finishes.
    Plan {
        scenario: PathBuf,
        /// Write the trajectory as JSON (CentroidalTrajectory field names).
        #[arg(long)]
        output: Option<PathBuf>,
        /// Write plots (CoM path, angular momentum per iteration, normal forces) here.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Override a solver setting, e.g. --set time_step=0.01 (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<centroidal_session::SettingOverride>,
        /// Also write every iterate's trajectory to the JSON (as `iterates`).
        #[arg(long)]
        all_iterates: bool,
    },
    /// Decide with the LP P1 whether the state can be brought to rest over the plan.
    Capturable {
        scenario: PathBuf,
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<centroidal_session::SettingOverride>,
    },
    /// The capture region (the paper's Fig. 1): the initial states of a 2-D slice from
    /// which P1 can bring the robot to rest over the plan, as an inner and an outer polygon
    /// within --tolerance of each other.
    CaptureRegion {
        scenario: PathBuf,
        /// The two state coordinates of the slice (the rest held at the state's values):
        /// com.x,com.y or com_velocity.x,com_velocity.y (also com.z, com_velocity.z, or a
        /// position and the velocity along the same axis).
        #[arg(long, default_value = "com.x,com.y")]
        slice: String,
        /// Largest distance between the inner and outer polygons (m or m/s).
        #[arg(long, default_value_t = 1e-3)]
        tolerance: f64,
        /// Half-width of the window around the state's point the region is bounded to.
        #[arg(long, default_value_t = 10.0)]
        window: f64,
        /// Support LPs at most.
        #[arg(long, default_value_t = 400)]
        max_lps: usize,
        /// Write the region as JSON (docs/cli.md, "capture-region").
        #[arg(long)]
        output: Option<PathBuf>,
        /// Write capture_region.svg (the region over the contacts) here.
        #[arg(long)]
        plot: Option<PathBuf>,
        #[arg(long = "set", value_name = "NAME=VALUE")]
        set: Vec<centroidal_session::SettingOverride>,
    },
    /// Run the ROS 2 node `centroidal_planner` (topics /centroidal/*) until SIGINT or
    /// SIGTERM. ROS_DOMAIN_ID selects the domain.
    Node {
        /// ROS namespace of the node (its parameter services); topics stay /centroidal/*.
        #[arg(long, default_value = "/")]
        namespace: String,
        /// ROS 2 parameters YAML (`centroidal_planner: ros__parameters: ...`).
        #[arg(long)]
        params_file: Option<PathBuf>,
        #[arg(long = "remap", value_name = "FROM:=TO", help = node_commands::REMAP_HELP)]
        remap: Vec<centroidal_ros::Remap>,
        /// Record the session to this MCAP file (sets the `record_path` parameter;
        /// numbered FILE_0.mcap, FILE_1.mcap, ... when record_max_bytes or
        /// record_max_seconds splits it).
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// SROS2 enclave of the node in ROS_SECURITY_KEYSTORE (as `--ros-args --enclave`),
        /// e.g. /centroidal_planner; used with ROS_SECURITY_ENABLE=true
        /// (ROS_SECURITY_STRATEGY=Enforce: refuse to start without a valid one;
        /// ROS_SECURITY_ENCLAVE_OVERRIDE wins over it).
        #[arg(long, value_name = "ENCLAVE")]
        enclave: Option<String>,
    },
    /// Start the node in this process, send it a scenario over DDS on this machine and
    /// print the trajectory it publishes (no ROS install needed).
    Demo {
        /// Scenario to send (default: the built-in one).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Write plots of the received trajectories here.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Record the session on the node to this MCAP file (its `record_path`).
        #[arg(long, value_name = "FILE")]
        record: Option<PathBuf>,
        /// SROS2 enclave of the node in ROS_SECURITY_KEYSTORE (as `--ros-args --enclave`),
        /// e.g. /centroidal_planner; used with ROS_SECURITY_ENABLE=true
        /// (ROS_SECURITY_STRATEGY=Enforce: refuse to start without a valid one;
        /// ROS_SECURITY_ENCLAVE_OVERRIDE wins over it).
        #[arg(long, value_name = "ENCLAVE")]
        enclave: Option<String>,
        /// SROS2 enclave of the demo's peer (publishes the plan and the state, reads
        /// the trajectory), e.g. /robot_stack of scripts/sros2-keystore.sh.
        #[arg(long, value_name = "ENCLAVE", default_value = "/robot_stack")]
        peer_enclave: String,
    },
    /// Rewrite an MCAP file whose writer was killed (no summary, unfinished chunk) into
    /// a valid one, keeping every message of its closed chunks.
    Recover { input: PathBuf, output: PathBuf },
    /// Redo a recorded session offline with the node's code: every recorded trajectory
    /// solved again from the same state, plan and warm start, and compared with the
    /// recorded one; a recording of the inputs only is replanned by simulating the
    /// node's scheduling from the log times. With --realtime, publish
    /// the recorded plans and states on DDS instead, at their recorded pace, for a
    /// running `centroidal node` (ROS_DOMAIN_ID selects the domain).
    Replay {
        input: PathBuf,
        /// Write the inputs and the new trajectories to this MCAP file.
        #[arg(long, conflicts_with = "realtime")]
        output: Option<PathBuf>,
        /// Override a recorded solver setting, e.g. --set time_step=0.01 (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE", conflicts_with = "realtime")]
        set: Vec<centroidal_session::SettingOverride>,
        /// Simulate the node's scheduling from the log times even when the recording
        /// holds the node's trajectories (which are then compared where they match).
        #[arg(long, conflicts_with = "realtime")]
        simulate: bool,
        /// Republish the recorded inputs on DDS at their recorded pace (by log time),
        /// then exit.
        #[arg(long)]
        realtime: bool,
        /// With --realtime: publish a recorded topic under another name, FROM:=TO.
        #[arg(long = "remap", value_name = "FROM:=TO", requires = "realtime")]
        remap: Vec<centroidal_ros::Remap>,
        /// With --realtime: the SROS2 enclave of the publishing participant (used with
        /// ROS_SECURITY_ENABLE=true), e.g. /robot_stack.
        #[arg(long, value_name = "ENCLAVE", requires = "realtime")]
        enclave: Option<String>,
    },
}

pub fn main_entry() -> i32 {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() {
                EXIT_BAD_INPUT
            } else {
                EXIT_OK
            };
            let _ = e.print();
            return code;
        }
    };
    match cli.command {
        Command::Plan {
            scenario,
            output,
            plot,
            set,
            all_iterates,
        } => commands::plan(
            &scenario,
            output.as_deref(),
            plot.as_deref(),
            &set,
            all_iterates,
        ),
        Command::Capturable { scenario, set } => commands::capturable(&scenario, &set),
        Command::CaptureRegion {
            scenario,
            slice,
            tolerance,
            window,
            max_lps,
            output,
            plot,
            set,
        } => capture_commands::capture_region(&capture_commands::CaptureRegionArgs {
            scenario: &scenario,
            slice: &slice,
            tolerance,
            window,
            max_lps,
            output: output.as_deref(),
            plot: plot.as_deref(),
            overrides: &set,
        }),
        Command::Node {
            namespace,
            params_file,
            remap,
            record,
            enclave,
        } => node_commands::node_with_options(
            &namespace,
            params_file.as_deref(),
            &remap,
            record.as_deref(),
            enclave.as_deref(),
        ),
        Command::Demo {
            scenario,
            plot,
            record,
            enclave,
            peer_enclave,
        } => node_commands::demo_with_record(
            scenario.as_deref(),
            plot.as_deref(),
            record.as_deref(),
            enclave.as_deref(),
            &peer_enclave,
        ),
        Command::Recover { input, output } => record_commands::recover(&input, &output),
        Command::Replay {
            input,
            realtime: true,
            remap,
            enclave,
            ..
        } => record_commands::replay_realtime(&input, &remap, enclave.as_deref()),
        Command::Replay {
            input,
            output,
            set,
            simulate,
            ..
        } => record_commands::replay(&input, output.as_deref(), &set, simulate),
    }
}
