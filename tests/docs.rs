//! The settings documented for users (docs/settings.md) are the ones the node declares:
//! the same names in the same table (planner settings, node parameters), with the
//! type and the default the code gives them. A setting added, renamed or given a new
//! default without its documentation fails here. docs/security.md's permissions and
//! variables are checked the same way, against scripts/sros2-keystore.sh and
//! crates/ros/src/security.rs.

use centroidal_core::model::{SettingKind, SettingValue};
use centroidal_session::NodeSettings;
use std::collections::BTreeMap;

/// One row of a settings table: name, type, default, as written.
struct Row {
    kind: String,
    default: String,
}

/// The rows of the table under `## {heading}` in docs/settings.md, by name.
fn table(heading: &str) -> BTreeMap<String, Row> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/settings.md");
    let text = std::fs::read_to_string(&path).expect("docs/settings.md exists");
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with(&format!("{heading}\n")))
        .unwrap_or_else(|| panic!("docs/settings.md has no section {heading:?}"));
    let mut rows = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert!(
            cells.len() >= 6,
            "name, type, default, accepted, meaning: {line}"
        );
        let name = cells[1].trim_matches('`').to_string();
        let row = Row {
            kind: cells[2].to_string(),
            default: cells[3].trim_matches('`').to_string(),
        };
        assert!(rows.insert(name.clone(), row).is_none(), "{name} twice");
    }
    rows
}

fn kind_name(kind: SettingKind) -> &'static str {
    match kind {
        SettingKind::Float => "double",
        SettingKind::Int => "integer",
        SettingKind::Bool => "bool",
        SettingKind::Text => "string",
    }
}

/// Whether the documented default text is the code's default value.
fn same_default(documented: &str, value: &SettingValue) -> bool {
    match value {
        SettingValue::Float(v) => documented.parse::<f64>() == Ok(*v),
        SettingValue::Int(v) => documented.parse::<i64>() == Ok(*v),
        SettingValue::Bool(v) => documented == v.to_string(),
        SettingValue::Text(t) if t.is_empty() => documented == "empty",
        SettingValue::Text(t) => documented == t,
    }
}

#[test]
fn docs_settings_lists_every_parameter_with_its_type_and_default() {
    let defaults = NodeSettings::default();
    let mut problems = Vec::new();
    for (heading, planner) in [("Planner settings", true), ("Node parameters", false)] {
        let mut documented = table(heading);
        for info in NodeSettings::parameters().filter(|p| p.planner == planner) {
            let Some(row) = documented.remove(info.name) else {
                problems.push(format!("{}: not in \"{heading}\"", info.name));
                continue;
            };
            if row.kind != kind_name(info.kind) {
                problems.push(format!(
                    "{}: documented as {}, declared as {}",
                    info.name,
                    row.kind,
                    kind_name(info.kind)
                ));
            }
            let value = defaults.get(info.name).expect("a declared parameter");
            if !same_default(&row.default, &value) {
                problems.push(format!(
                    "{}: documented default {:?}, the code's {value}",
                    info.name, row.default
                ));
            }
        }
        for name in documented.keys() {
            problems.push(format!(
                "{name}: in \"{heading}\" but not a parameter of it"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "docs/settings.md and the settings disagree:\n{}",
        problems.join("\n")
    );
}

/// docs/security.md's tables of permissions are what scripts/sros2-keystore.sh grants
/// the node's and the robot stack's enclaves (the script's permissions list exactly
/// what the node creates: tests/node_sros2.rs), and its table of variables names the
/// `ROS_SECURITY_*` variables crates/ros/src/security.rs reads.
#[test]
fn docs_security_lists_the_permissions_the_keystore_grants_and_the_variables() {
    use std::collections::BTreeSet;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("docs/security.md")).unwrap();
    let cells = |line: &str| -> Vec<String> {
        line.split('|')
            .map(|c| c.trim().trim_matches('`').to_string())
            .filter(|c| !c.is_empty())
            .collect()
    };
    let mut documented = BTreeSet::new();
    let mut variables = BTreeSet::new();
    for line in text.lines().filter(|l| l.starts_with("| `")) {
        match cells(line).as_slice() {
            [enclave, permission, topic] if enclave.starts_with('/') => {
                documented.insert((enclave.clone(), permission.clone(), topic.clone()));
            }
            [variable, _] if variable.starts_with("ROS_SECURITY_") => {
                variables.insert(variable.clone());
            }
            _ => {}
        }
    }

    let keystore = std::env::temp_dir().join(format!("centroidal-docs-ks-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&keystore);
    let out = std::process::Command::new(root.join("scripts/sros2-keystore.sh"))
        .arg(&keystore)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mut granted = BTreeSet::new();
    for enclave in ["/centroidal_planner", "/robot_stack"] {
        let xml = std::fs::read_to_string(
            keystore
                .join("enclaves")
                .join(enclave.trim_start_matches('/'))
                .join("permissions.xml"),
        )
        .unwrap();
        for permission in ["publish", "subscribe"] {
            let section = xml
                .split(&format!("<{permission}>"))
                .nth(1)
                .and_then(|s| s.split(&format!("</{permission}>")).next())
                .unwrap_or_else(|| panic!("{enclave}: no <{permission}>"));
            for topic in section.split("<topic>").skip(1) {
                let topic = topic.split("</topic>").next().unwrap().trim();
                granted.insert((
                    enclave.to_string(),
                    permission.to_string(),
                    topic.to_string(),
                ));
            }
        }
    }
    let _ = std::fs::remove_dir_all(&keystore);
    let missing: Vec<_> = granted.difference(&documented).collect();
    let extra: Vec<_> = documented.difference(&granted).collect();
    assert!(
        missing.is_empty() && extra.is_empty(),
        "docs/security.md: granted but not documented {missing:?}; documented but not granted {extra:?}"
    );

    let source = std::fs::read_to_string(root.join("crates/ros/src/security.rs")).unwrap();
    let read: BTreeSet<String> = source
        .split("get(\"")
        .skip(1)
        .chain(source.split("non_empty(\"").skip(1))
        .filter_map(|s| s.split('"').next())
        .filter(|v| v.starts_with("ROS_SECURITY_"))
        .map(str::to_string)
        .collect();
    assert!(!read.is_empty());
    assert_eq!(
        read, variables,
        "docs/security.md's variables and those crates/ros/src/security.rs reads"
    );
}

/// A number written with as many digits as it is known to: the unit of its last digit.
fn last_digit_unit(written: &str) -> f64 {
    let (mantissa, exponent) = match written.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().expect("an exponent")),
        None => (written, 0),
    };
    let decimals = mantissa.split_once('.').map_or(0, |(_, d)| d.len()) as i32;
    10f64.powi(exponent - decimals)
}

/// README.md's scenario table is what `centroidal plan` prints for each shipped
/// scenario with the default settings: knots, variables, iterations and the last
/// iteration's cost (to the digits written), or an empty cell where it does not converge.
#[test]
fn readme_scenario_table_is_what_the_cli_gives() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let section = readme
        .split("\n## ")
        .find(|s| s.starts_with("Scenario files\n"))
        .expect("README.md has a section Scenario files");
    let rows: Vec<Vec<String>> = section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| l.split('|').map(|c| c.trim().to_string()).collect())
        .collect();
    let mut shipped: Vec<String> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().into_string().unwrap();
            name.strip_suffix(".yaml").map(str::to_string)
        })
        .collect();
    shipped.sort();
    let mut listed: Vec<String> = rows.iter().map(|r| r[1].trim_matches('`').into()).collect();
    listed.sort();
    assert_eq!(
        listed, shipped,
        "README.md's table lists every shipped scenario once"
    );
    for row in &rows {
        let name = row[1].trim_matches('`');
        let (knots, variables, iterations, cost) = (&row[3], &row[4], &row[5], &row[6]);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"))
            .arg("plan")
            .arg(root.join("scenarios").join(format!("{name}.yaml")))
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout).into_owned()
            + &String::from_utf8_lossy(&out.stderr);
        let first = text
            .lines()
            .find(|l| l.starts_with("plan '"))
            .unwrap_or_else(|| panic!("{name}: no plan line:\n{text}"));
        assert!(
            first.contains(&format!(" {knots} knots, {variables} variables,")),
            "{name}: README says {knots} knots, {variables} variables; the CLI: {first}"
        );
        let status = text
            .lines()
            .find_map(|l| l.strip_prefix("status: "))
            .unwrap_or_else(|| panic!("{name}: no status:\n{text}"));
        if iterations.is_empty() {
            assert_ne!(
                status, "CONVERGED",
                "{name}: README says it does not converge"
            );
            continue;
        }
        assert_eq!(status, "CONVERGED", "{name}:\n{text}");
        // The iteration rows: number, cost, step, ms, IPM iterations or KKT factorisations, residual.
        let last = text
            .lines()
            .rev()
            .find(|l| {
                let cells: Vec<&str> = l.split_whitespace().collect();
                cells.len() == 6 && cells[0].parse::<usize>().is_ok()
            })
            .unwrap_or_else(|| panic!("{name}: no iteration rows:\n{text}"));
        let cells: Vec<&str> = last.split_whitespace().collect();
        assert_eq!(
            cells[0], iterations,
            "{name}: Newton steps or iterations:\n{text}"
        );
        let got: f64 = cells[1].parse().unwrap();
        let written: f64 = cost.parse().unwrap();
        assert!(
            (got - written).abs() <= last_digit_unit(cost),
            "{name}: README says cost {cost}, the CLI {got:e}"
        );
    }
}
