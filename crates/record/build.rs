//! Embeds the revision recordings carry (`git_revision` of every file's `centroidal`
//! record, docs/recordings.md "The `centroidal` record") as CENTROIDAL_GIT_REVISION, read by
//! `writer::git_revision`. It lives here, in the crate that writes recordings, so that
//! every binary and test that records (the node, `centroidal replay`, the demo) carries
//! the same value.
//!
//! - A CENTROIDAL_GIT_REVISION set in the environment (source tarballs, CI) wins.
//! - Else, when this crate's sources are tracked in a git checkout (a worktree too,
//!   whose `.git` is a file), the full commit id of `git rev-parse HEAD`. The script
//!   reruns when HEAD or the branch it points to moves (the files git keeps them in,
//!   found through git itself, so worktrees and packed refs are covered).
//! - Else (a crate built outside git) the crate version, e.g. `0.1.0`.

use std::path::{Path, PathBuf};
use std::process::Command;

/// `git -C dir ARGS`, its trimmed stdout when it succeeds.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    Command::new("git")
        .arg("-C")
        .arg(dir)
        .args(args)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
}

fn main() {
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-env-changed=CENTROIDAL_GIT_REVISION");
    if let Ok(revision) = std::env::var("CENTROIDAL_GIT_REVISION") {
        println!("cargo:rustc-env=CENTROIDAL_GIT_REVISION={revision}");
        return;
    }
    let dir = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("set by cargo"));
    // Only a checkout that holds these sources: not a parent repository the crate was
    // unpacked into untracked (e.g. cargo's registry inside someone's home in git).
    let tracked = git(&dir, &["ls-files", "--error-unmatch", "Cargo.toml"]).is_some();
    let revision = if tracked {
        git(&dir, &["rev-parse", "HEAD"])
    } else {
        None
    };
    match revision {
        Some(revision) => {
            // Rerun when HEAD moves: HEAD itself (per worktree), the branch's ref file and
            // packed-refs (shared by all worktrees). Only existing paths: a missing one
            // would make cargo rerun this script on every build.
            let mut watched = Vec::new();
            if let Some(git_dir) = git(&dir, &["rev-parse", "--absolute-git-dir"]) {
                watched.push(Path::new(&git_dir).join("HEAD"));
            }
            if let Some(common) = git(&dir, &["rev-parse", "--git-common-dir"]) {
                let common = dir.join(common);
                if let Some(reference) = git(&dir, &["symbolic-ref", "-q", "HEAD"]) {
                    let file = common.join(reference);
                    // A branch only in packed-refs gets its loose file at the next
                    // commit: watch the folder it will appear in.
                    match file.parent() {
                        Some(folder) if !file.is_file() => watched.push(folder.to_path_buf()),
                        _ => watched.push(file),
                    }
                }
                watched.push(common.join("packed-refs"));
            }
            for path in watched.into_iter().filter(|p| p.exists()) {
                println!("cargo:rerun-if-changed={}", path.display());
            }
            println!("cargo:rustc-env=CENTROIDAL_GIT_REVISION={revision}");
        }
        None => {
            let version = std::env::var("CARGO_PKG_VERSION").expect("set by cargo");
            println!("cargo:rustc-env=CENTROIDAL_GIT_REVISION={version}");
        }
    }
}
