//! The workspace is the architecture: each crate's dependency tree, as `cargo tree`
//! resolves it, holds only what its layer may know about. The planning core has no ROS,
//! DDS, MCAP, plotting or command-line crates; the messages nothing of the planner, no
//! DDS or files; recording nothing of the planner and no DDS; the session no DDS. And the crates each manifest declares are the ones
//! docs/architecture.md documents, so the documented layering is the built one.

mod common;

use std::collections::BTreeSet;
use std::process::Command;

/// Every package in `krate`'s normal (non-dev) dependency tree, itself included.
fn dependency_tree(krate: &str) -> BTreeSet<String> {
    let out = Command::new(env!("CARGO"))
        .args([
            "tree",
            "--offline",
            "--locked",
            "-p",
            krate,
            "-e",
            "normal,build",
            "--prefix",
            "none",
            "--format",
            "{p}",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo tree runs");
    assert!(
        out.status.success(),
        "cargo tree -p {krate} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .filter_map(|l| l.split_whitespace().next())
        .map(str::to_string)
        .collect()
}

fn assert_none_of(krate: &str, tree: &BTreeSet<String>, forbidden: &[&str]) {
    let found: Vec<_> = forbidden.iter().filter(|f| tree.contains(**f)).collect();
    assert!(
        found.is_empty(),
        "{krate} depends on {found:?}, which its layer must not know about"
    );
}

#[test]
fn each_layer_depends_only_on_what_it_may_know() {
    let dds = ["ros2-client", "rustdds"];
    let files = ["mcap"];
    let front_end = ["plotters", "clap", "signal-hook"];
    for (krate, forbidden) in [
        (
            "centroidal-core",
            [
                &dds[..],
                &files,
                &front_end,
                &["serde_norway", "cdr-encoding"],
            ]
            .concat(),
        ),
        // The messages know nothing of the planner: a user who wants only the types
        // does not build the solver.
        (
            "centroidal-msgs",
            [
                &dds[..],
                &files,
                &front_end,
                &["centroidal-core", "clarabel", "nalgebra"],
            ]
            .concat(),
        ),
        // Recording is MCAP and rosbag2, nothing of the planner or the node.
        (
            "centroidal-record",
            [
                &dds[..],
                &front_end,
                &[
                    "centroidal-core",
                    "centroidal-session",
                    "clarabel",
                    "nalgebra",
                ],
            ]
            .concat(),
        ),
        // The session reads and writes recordings (replay) through centroidal-record.
        ("centroidal-session", [&dds[..], &front_end].concat()),
        // ros2-client itself depends on clap, so only the plots are kept out here.
        ("centroidal-ros", vec!["plotters", "signal-hook"]),
    ] {
        assert_none_of(krate, &dependency_tree(krate), &forbidden);
    }
}

/// The table of docs/architecture.md "Crates": each crate with the workspace crates
/// and the other crates it is documented to use, in the table's order (lowest first).
struct DocumentedCrate {
    name: String,
    workspace: BTreeSet<String>,
    other: BTreeSet<String>,
}

/// The names written `like this` in a table cell ("(optional, feature `serde`)" notes
/// name features, not crates, and are skipped).
fn quoted_names(cell: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for item in cell.split(',') {
        let item = item.split('(').next().unwrap_or("");
        let mut parts = item.split('`');
        if let (Some(_), Some(name), Some(_)) = (parts.next(), parts.next(), parts.next()) {
            names.insert(name.trim().to_string());
        }
    }
    names
}

fn documented_crates() -> Vec<DocumentedCrate> {
    let section = common::doc_section("docs/architecture.md", "Crates");
    let rows: Vec<DocumentedCrate> = section
        .lines()
        .filter(|l| l.starts_with("| `centroidal"))
        .map(|line| {
            let cells: Vec<&str> = line.split('|').map(str::trim).collect();
            // "", crate, folder, what, workspace crates, other crates, ""
            assert_eq!(cells.len(), 7, "a row of five cells: {line}");
            DocumentedCrate {
                name: cells[1].trim_matches('`').to_string(),
                workspace: quoted_names(cells[4]),
                other: quoted_names(cells[5]),
            }
        })
        .collect();
    assert!(!rows.is_empty(), "no crate rows in docs/architecture.md");
    rows
}

/// Every workspace package with the names of its normal and build dependencies, as
/// `cargo metadata` reads the manifests.
fn declared_dependencies() -> Vec<(String, BTreeSet<String>)> {
    let out = Command::new(env!("CARGO"))
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let metadata: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    metadata["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|package| {
            let dependencies = package["dependencies"]
                .as_array()
                .expect("dependencies")
                .iter()
                .filter(|d| d["kind"].is_null() || d["kind"] == "build")
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (package["name"].as_str().unwrap().to_string(), dependencies)
        })
        .collect()
}

#[test]
fn the_documented_crates_and_dependencies_are_the_manifests() {
    let documented = documented_crates();
    let declared = declared_dependencies();
    let names = |it: &mut dyn Iterator<Item = String>| it.collect::<BTreeSet<_>>();
    assert_eq!(
        names(&mut documented.iter().map(|c| c.name.clone())),
        names(&mut declared.iter().map(|(n, _)| n.clone())),
        "docs/architecture.md lists other crates than the workspace has"
    );
    let workspace: BTreeSet<String> = declared.iter().map(|(n, _)| n.clone()).collect();
    let mut problems = Vec::new();
    for (name, dependencies) in &declared {
        let doc = documented.iter().find(|c| &c.name == name).unwrap();
        let (ours, other): (BTreeSet<String>, BTreeSet<String>) = dependencies
            .iter()
            .cloned()
            .partition(|d| workspace.contains(d));
        for (what, built, written) in [
            ("workspace crates", &ours, &doc.workspace),
            ("other crates", &other, &doc.other),
        ] {
            let undocumented: Vec<_> = built.difference(written).collect();
            let gone: Vec<_> = written.difference(built).collect();
            if !undocumented.is_empty() || !gone.is_empty() {
                problems.push(format!(
                    "{name} ({what}): declared but not documented {undocumented:?}, \
                     documented but not declared {gone:?}"
                ));
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/architecture.md and the manifests disagree:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_documented_layers_use_only_layers_above_them_in_the_table() {
    let documented = documented_crates();
    for (level, krate) in documented.iter().enumerate() {
        let below: BTreeSet<_> = documented[..level].iter().map(|c| &c.name).collect();
        let upward: Vec<_> = krate
            .workspace
            .iter()
            .filter(|d| !below.contains(d))
            .collect();
        assert!(
            upward.is_empty(),
            "docs/architecture.md: {} is listed before {upward:?}, which it uses",
            krate.name
        );
    }
}
