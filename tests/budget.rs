//! The problem-size budget through the command line: plans whose QP would not fit are
//! refused as INVALID_PLAN naming the cause, before anything is allocated for them (the
//! refusing process's peak RSS stays that of a small plan), and a plan within the budget
//! is still planned.

mod common;
use common::*;
use std::process::{Command, Stdio};

/// `n` SURFACE contacts on a grid, all active for `duration` s.
fn many_contacts(n: usize, duration: f64) -> String {
    let side = (n as f64).sqrt().ceil() as usize;
    let mut yaml = String::from("plan:\n  plan_id: many\n  mass: 60.0\n  contacts:\n");
    for i in 0..n {
        let (x, y) = (0.3 * (i % side) as f64, 0.3 * (i / side) as f64);
        yaml += &format!(
            "    - {{name: c{i}, type: 1, pose: {{position: {{x: {x}, y: {y}, z: 0.0}}}}, \
             half_length_x: 0.05, half_length_y: 0.05, friction_coefficient: 0.8}}\n"
        );
    }
    let names: Vec<String> = (0..n).map(|i| format!("c{i}")).collect();
    yaml += &format!(
        "  phases:\n    - {{duration: {duration}, active_contacts: [{}]}}\n",
        names.join(", ")
    );
    let centre = 0.15 * (side as f64 - 1.0);
    yaml += &format!("state:\n  com: {{x: {centre}, y: {centre}, z: 0.9}}\n");
    yaml
}

struct Run {
    code: i32,
    stdout: String,
    stderr: String,
    /// Peak resident set of the process, kB (getrusage's ru_maxrss of that child).
    max_rss_kb: i64,
}

/// Runs `centroidal plan FILE [ARGS]` and reads its own peak RSS with wait4.
#[allow(clippy::zombie_processes)] // reaped by wait4, which std cannot do with rusage
fn plan_with_rss(file: &std::path::Path, extra: &[&str]) -> Run {
    let child = Command::new(env!("CARGO_BIN_EXE_centroidal"))
        .arg("plan")
        .arg(file)
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("binary runs");
    let pid = child.id() as libc::pid_t;
    let drain = |mut pipe: Box<dyn std::io::Read + Send>| {
        std::thread::spawn(move || {
            let mut s = String::new();
            pipe.read_to_string(&mut s).unwrap();
            s
        })
    };
    let stdout = drain(Box::new(child.stdout.expect("piped")));
    let stderr = drain(Box::new(child.stderr.expect("piped")));
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid, and wait4 fills it for our own child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(waited, pid, "wait4 failed");
    Run {
        code: if libc::WIFEXITED(status) {
            libc::WEXITSTATUS(status)
        } else {
            -1
        },
        stdout: stdout.join().unwrap(),
        stderr: stderr.join().unwrap(),
        max_rss_kb: usage.ru_maxrss,
    }
}

fn scratch(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("centroidal-budget-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn oversized_plans_are_refused_before_allocating_and_small_ones_are_planned() {
    // The reference: a plan within the budget, planned to the end.
    let small = scratch("small.yaml", &many_contacts(4, 1.0));
    let ok = plan_with_rss(&small, &[]);
    assert_eq!(ok.code, 0, "{}", ok.stderr);
    assert!(
        ok.stdout.contains("CONVERGED"),
        "{}{}",
        ok.stdout,
        ok.stderr
    );

    // 300 contacts all active for 20 s: refused by the per-phase contact count.
    let crowd = scratch("crowd.yaml", &many_contacts(300, 20.0));
    let r = plan_with_rss(&crowd, &[]);
    assert_eq!(r.code, 2, "{}", r.stderr);
    assert!(
        r.stderr.contains("INVALID_PLAN")
            && r.stderr
                .contains("plan.phases[0].active_contacts = 300 contacts"),
        "{}",
        r.stderr
    );

    // 64 contacts (the per-phase limit) for 20 s at 0.02 s: 1001 knots, well under
    // max_knots, but a QP of several GB: refused by the memory budget, naming it.
    let heavy = scratch("heavy.yaml", &many_contacts(64, 20.0));
    let h = plan_with_rss(&heavy, &[]);
    assert_eq!(h.code, 2, "{}", h.stderr);
    assert!(
        h.stderr
            .contains("INVALID_PLAN: plan = 1 phases over 20.000 s, up to 64 active contacts")
            && h.stderr.contains("more than max_memory_mb = 1024"),
        "{}",
        h.stderr
    );
    // A tighter budget refuses even the small plan, with the setting's value.
    let t = plan_with_rss(&small, &["--set", "max_memory_mb=2"]);
    assert_eq!(t.code, 2, "{}", t.stderr);
    assert!(t.stderr.contains("max_memory_mb = 2"), "{}", t.stderr);

    // Flat memory: refusing the big plans took no more than planning the small one
    // (parsing the YAML of 300 contacts included), far below what their QPs would.
    for (name, run) in [("crowd", &r), ("heavy", &h)] {
        eprintln!(
            "{name}: peak RSS {} kB (small plan solved: {} kB)",
            run.max_rss_kb, ok.max_rss_kb
        );
        assert!(
            run.max_rss_kb < ok.max_rss_kb + 20 * 1024,
            "{name}: refusing took {} kB, solving a small plan {} kB",
            run.max_rss_kb,
            ok.max_rss_kb
        );
    }
    let _ = std::fs::remove_dir_all(small.parent().unwrap());
    let _ = repo();
}
