//! Embeds the git revision as CENTROIDAL_GIT_REVISION (read by `record::writer::git_revision`,
//! written into every recording). Cheap: one `git rev-parse`, rerun only when HEAD or the
//! branch it points to moves. Without `.git` or `git` the revision is "unknown"; a
//! CENTROIDAL_GIT_REVISION set in the environment (source tarballs, CI) wins.

use std::path::Path;
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=CENTROIDAL_GIT_REVISION");
    if let Ok(revision) = std::env::var("CENTROIDAL_GIT_REVISION") {
        println!("cargo:rustc-env=CENTROIDAL_GIT_REVISION={revision}");
        return;
    }
    let git = Path::new(".git");
    // Only existing paths: a missing one would make cargo rerun this script every build.
    if git.join("HEAD").is_file() {
        println!("cargo:rerun-if-changed=.git/HEAD");
        if let Ok(head) = std::fs::read_to_string(git.join("HEAD")) {
            if let Some(reference) = head.trim().strip_prefix("ref: ") {
                let path = git.join(reference);
                if path.is_file() {
                    println!("cargo:rerun-if-changed=.git/{reference}");
                }
            }
        }
        if git.join("packed-refs").is_file() {
            println!("cargo:rerun-if-changed=.git/packed-refs");
        }
    }
    let revision = Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=CENTROIDAL_GIT_REVISION={revision}");
}
