//! `/centroidal/capture_region`: with the `capture_region_rate` parameter > 0, the
//! capture region (CoM x/y at the state's height and velocity, the paper's Fig. 1) of the
//! plan and state of the latest solve, as `geometry_msgs/PolygonStamped`, which rviz2
//! and Foxglove draw without plugins.
//!
//! The polygon is the region's inner polygon (every point of it is capturable), in the
//! plan's frame at the state's CoM height, stamped with the state's time. An empty
//! region is published as a polygon without points, so displays clear. The region is
//! computed on a thread of its own, at most `capture_region_rate` times per second,
//! always for the newest solve offered (one slot: a faster stream of states replaces
//! what has not started, so nothing queues up), and never delays the planner's thread.

use super::recording::Recording;
use super::Logger;
use centroidal_core::model::{CentroidalState, ContactPlan, PlannerSettings};
use centroidal_core::solve::capture_region::{CaptureRegion, CaptureRegionOptions, Slice};
use centroidal_core::solve::capture_region_until;
use centroidal_msgs::messages::Header;
use centroidal_record::{schema, MessageTimes};
use centroidal_session::job::SolveJob;
use ros2_client::Publisher;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The topic's base name under `/centroidal`.
pub const CAPTURE_REGION: &str = "capture_region";
/// The full default name.
pub const CAPTURE_REGION_TOPIC: &str = "/centroidal/capture_region";

/// Inner and outer polygons within 5 mm of each other: finer than a display shows,
/// coarse enough for a few tens of LPs.
pub const TOLERANCE: f64 = 5e-3;
/// Support LPs per region at most, so that one region cannot hold the thread for long.
pub const MAX_LPS: usize = 120;

pub use centroidal_msgs::messages::{Point32, Polygon, PolygonStamped};

/// The message of a region: its inner polygon at the CoM height of `state`.
pub fn polygon_message(
    header: Header,
    state: &CentroidalState,
    region: &CaptureRegion,
) -> PolygonStamped {
    let z = state.com.z as f32;
    PolygonStamped {
        header,
        polygon: Polygon {
            points: region
                .inner
                .iter()
                .map(|p| Point32 {
                    x: p[0] as f32,
                    y: p[1] as f32,
                    z,
                })
                .collect(),
        },
    }
}

struct Job {
    plan_id: String,
    header: Header,
    plan: ContactPlan,
    state: CentroidalState,
    settings: PlannerSettings,
    rate: f64,
}

#[derive(Default)]
struct Slot {
    job: Option<Job>,
    stop: bool,
}

struct Shared {
    slot: Mutex<Slot>,
    wake: Condvar,
    stop: AtomicBool,
}

/// The capture-region thread and its one-job slot.
pub struct CaptureRegionPublisher {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

fn lock(shared: &Shared) -> std::sync::MutexGuard<'_, Slot> {
    shared.slot.lock().unwrap_or_else(|p| p.into_inner())
}

impl CaptureRegionPublisher {
    /// Starts the thread; `topic` is the full (remapped) name, as recorded.
    pub fn start(
        publisher: Publisher<PolygonStamped>,
        recording: Arc<Recording>,
        topic: String,
        log: Logger,
    ) -> Result<Self, String> {
        let shared = Arc::new(Shared {
            slot: Mutex::new(Slot::default()),
            wake: Condvar::new(),
            stop: AtomicBool::new(false),
        });
        let worker = Arc::clone(&shared);
        let thread = std::thread::Builder::new()
            .name("capture-region".into())
            .spawn(move || run(&worker, &publisher, &recording, &topic, &log))
            .map_err(|e| format!("cannot start the capture region thread: {e}"))?;
        Ok(CaptureRegionPublisher {
            shared,
            thread: Some(thread),
        })
    }

    /// Offers the plan and state of a solve about to start; with `rate` 0 nothing is done.
    pub fn offer(&self, job: &SolveJob, rate: f64) {
        if rate <= 0.0 {
            return;
        }
        let mut slot = lock(&self.shared);
        slot.job = Some(Job {
            plan_id: job.plan_id.clone(),
            header: job.header.clone(),
            plan: job.plan.clone(),
            state: job.state,
            settings: job.settings.clone(),
            rate,
        });
        self.shared.wake.notify_all();
    }

    /// Stops the thread (a region being computed stops at its next LP) and joins it.
    pub fn stop(mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        lock(&self.shared).stop = true;
        self.shared.wake.notify_all();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn run(
    shared: &Shared,
    publisher: &Publisher<PolygonStamped>,
    recording: &Recording,
    topic: &str,
    log: &Logger,
) {
    let mut last_start: Option<Instant> = None;
    loop {
        let job = {
            let mut slot = lock(shared);
            loop {
                if slot.stop {
                    return;
                }
                // The rate counts from the start of the previous region.
                let due = match (&slot.job, last_start) {
                    (Some(job), Some(last)) => last + Duration::from_secs_f64(1.0 / job.rate),
                    (Some(_), None) => Instant::now(),
                    (None, _) => {
                        slot = shared.wake.wait(slot).unwrap_or_else(|p| p.into_inner());
                        continue;
                    }
                };
                let now = Instant::now();
                if now >= due {
                    break slot.job.take().expect("checked above");
                }
                slot = shared
                    .wake
                    .wait_timeout(slot, due - now)
                    .unwrap_or_else(|p| p.into_inner())
                    .0;
            }
        };
        last_start = Some(Instant::now());
        let options = CaptureRegionOptions {
            tolerance: TOLERANCE,
            max_lps: MAX_LPS,
            ..CaptureRegionOptions::default()
        };
        let stop = || shared.stop.load(Ordering::SeqCst);
        let region = match capture_region_until(
            &job.plan,
            &job.state,
            &job.settings,
            Slice::COM_XY,
            &options,
            &stop,
        ) {
            Ok(r) => r,
            Err(e) => {
                log.warn(&format!("plan '{}': no capture region: {e}", job.plan_id));
                continue;
            }
        };
        if stop() {
            return;
        }
        let message = polygon_message(job.header, &job.state, &region);
        recording.record(
            topic,
            schema::POLYGON_STAMPED,
            &message,
            MessageTimes::sent_now(),
        );
        if let Err(e) = publisher.publish(message) {
            log.warn(&format!(
                "cannot publish the capture region of plan '{}': {e:?}",
                job.plan_id
            ));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use centroidal_core::model::SettingValue;
    use centroidal_session::NodeSettings;

    #[test]
    fn the_rate_is_off_by_default_and_validated_naming_it() {
        let mut s = NodeSettings::default();
        assert_eq!(s.capture_region_rate, 0.0);
        for bad in [-1.0, f64::NAN, 1e9, 1e-300] {
            let e = s
                .set("capture_region_rate", &SettingValue::Float(bad))
                .unwrap_err();
            assert_eq!(e.name, "capture_region_rate");
        }
        assert_eq!(
            s.set("capture_region_rate", &SettingValue::Float(2.0)),
            Ok(true)
        );
        assert_eq!(s.capture_region_rate, 2.0);
    }

    #[test]
    fn the_message_is_the_inner_polygon_at_the_com_height() {
        let state = CentroidalState {
            com: nalgebra::Vector3::new(0.1, 0.2, 0.9),
            com_velocity: nalgebra::Vector3::zeros(),
            angular_momentum: nalgebra::Vector3::zeros(),
        };
        let region = CaptureRegion {
            inner: vec![[0.0, 0.0], [1.0, 0.0], [0.5, 0.25]],
            ..empty_region()
        };
        let header = Header {
            frame_id: "world".into(),
            ..Header::default()
        };
        let m = polygon_message(header, &state, &region);
        assert_eq!(m.polygon.points.len(), 3);
        assert_eq!(
            m.polygon.points[2],
            Point32 {
                x: 0.5,
                y: 0.25,
                z: 0.9
            }
        );
        assert_eq!(m.header.frame_id, "world");
    }

    fn empty_region() -> CaptureRegion {
        CaptureRegion {
            slice: Slice::COM_XY,
            state_point: [0.0; 2],
            inner: vec![],
            outer: vec![],
            tolerance: 0.0,
            requested_tolerance: TOLERANCE,
            converged: true,
            empty: true,
            message: String::new(),
            window: [[0.0; 2]; 2],
            reaches_window: false,
            beyond_window: vec![],
            supports: vec![],
            lp_count: 0,
            ipm_iterations: 0,
            lp_seconds: 0.0,
            seconds: 0.0,
            max_certificate_margin: 0.0,
            max_verification_residual: 0.0,
            knots: 0,
            variables: 0,
        }
    }
}
