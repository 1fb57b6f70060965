//! The workspace is the architecture: each crate's dependency tree, as `cargo tree`
//! resolves it, holds only what its layer may know about. The planning core has no ROS,
//! DDS, MCAP, plotting or command-line crates; the message and session layers no DDS or
//! files; recording no DDS; and the workspace's own crates depend only downwards.

use std::collections::BTreeSet;
use std::process::Command;

/// The workspace crates, lowest layer first.
const LAYERS: [&str; 6] = [
    "centroidal-core",
    "centroidal-msgs",
    "centroidal-session",
    "centroidal-record",
    "centroidal-ros",
    "centroidal",
];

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
        ("centroidal-msgs", [&dds[..], &files, &front_end].concat()),
        (
            "centroidal-session",
            [&dds[..], &files, &front_end].concat(),
        ),
        ("centroidal-record", [&dds[..], &front_end].concat()),
        // ros2-client itself depends on clap, so only the plots are kept out here.
        ("centroidal-ros", vec!["plotters", "signal-hook"]),
    ] {
        assert_none_of(krate, &dependency_tree(krate), &forbidden);
    }
}

#[test]
fn workspace_crates_depend_only_downwards() {
    for (level, krate) in LAYERS.iter().enumerate() {
        let tree = dependency_tree(krate);
        let above: Vec<_> = LAYERS[level + 1..]
            .iter()
            .filter(|upper| tree.contains(**upper))
            .collect();
        assert!(above.is_empty(), "{krate} depends on {above:?}, above it");
    }
    // And the tree really is resolved: the top sees every layer.
    let top = dependency_tree("centroidal");
    for krate in LAYERS {
        assert!(
            top.contains(krate),
            "{krate} missing from the binary's tree"
        );
    }
}
