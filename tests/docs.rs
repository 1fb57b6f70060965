//! The settings documented for users (docs/settings.md) are the ones the node declares:
//! the same names in the same table (planner settings, node parameters), with the
//! type and the default the code gives them. A setting added, renamed or given a new
//! default without its documentation fails here, and so does a documented range that is
//! not the one the code checks. docs/security.md's permissions and
//! variables are checked the same way, against scripts/sros2-keystore.sh and
//! crates/ros/src/security.rs. README.md's and scenarios/README.md's scenario tables are
//! checked against what `centroidal plan` and `capturable` print, docs/cli.md's JSON
//! keys against what `plan` and `capture-region` write, and docs/topics.md's topic table
//! against the node's own (crates/ros/src/graph.rs).

mod common;

use centroidal_core::model::{SettingKind, SettingValue};
use centroidal_session::NodeSettings;
use std::collections::BTreeMap;

/// One row of a settings table: name, type, default, as written.
struct Row {
    kind: String,
    default: String,
    accepted: String,
}

/// The rows of the table under `## {heading}` in docs/settings.md, by name.
fn table(heading: &str) -> BTreeMap<String, Row> {
    let section = common::doc_section("docs/settings.md", heading);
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
            accepted: cells[4].to_string(),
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

/// What the "accepted" cell of a setting says, as values to try: those the code must
/// take and those it must refuse.
fn probes(name: &str, kind: SettingKind, accepted: &str) -> (Vec<SettingValue>, Vec<SettingValue>) {
    use SettingValue::{Bool, Float, Int, Text};
    let cell = accepted.trim();
    match kind {
        SettingKind::Bool => {
            assert!(
                cell.is_empty(),
                "{name}: a bool takes true and false: {cell:?}"
            );
            (vec![Bool(true), Bool(false)], vec![Text("yes".into())])
        }
        SettingKind::Text if cell == "any path" => {
            (vec![Text(String::new()), Text("a/b.mcap".into())], vec![])
        }
        SettingKind::Text => {
            // `a`, `b`, ...: exactly these.
            let values: Vec<SettingValue> = cell
                .split(", ")
                .map(|v| {
                    assert!(v.starts_with('`') && v.ends_with('`'), "{name}: {cell:?}");
                    Text(v.trim_matches('`').into())
                })
                .collect();
            (
                values,
                vec![Text("no_such_value".into()), Text(String::new())],
            )
        }
        SettingKind::Int => {
            let int = |t: &str| -> i64 { t.trim().replace(',', "").parse().unwrap() };
            if let Some(rest) = cell.strip_prefix("≥ ") {
                let lo = int(rest.split_whitespace().next().unwrap());
                (vec![Int(lo), Int(lo + 1_000_000)], vec![Int(lo - 1)])
            } else {
                let (lo, hi) = cell
                    .split_once(" to ")
                    .unwrap_or_else(|| panic!("{name}: \"A to B\" or \"≥ A\": {cell:?}"));
                let (lo, hi) = (int(lo), int(hi));
                (vec![Int(lo), Int(hi)], vec![Int(lo - 1), Int(hi + 1)])
            }
        }
        SettingKind::Float => {
            // [lo, hi] or (lo, hi], then a unit; "0, or [lo, hi]" also takes 0.
            let (zero, interval) = match cell.strip_prefix("0, or ") {
                Some(rest) => (true, rest),
                None => (false, cell),
            };
            let close = interval
                .find([']', ')'])
                .unwrap_or_else(|| panic!("{name}: an interval: {cell:?}"));
            let (open_lo, open_hi) = (interval.starts_with('('), &interval[close..=close] == ")");
            let (lo, hi) = interval[1..close].split_once(',').unwrap();
            let (lo, hi): (f64, f64) = (lo.trim().parse().unwrap(), hi.trim().parse().unwrap());
            let nudge = |v: f64| v.abs().max(1.0) * 1e-9;
            let mut take = vec![Float((lo + hi) / 2.0)];
            let mut refuse = vec![
                Float(f64::NAN),
                Float(f64::INFINITY),
                Float(f64::NEG_INFINITY),
            ];
            if open_lo {
                take.push(Float(lo + nudge(lo)));
                refuse.push(Float(lo));
            } else {
                take.push(Float(lo));
                refuse.push(Float(lo - nudge(lo)));
            }
            if open_hi {
                take.push(Float(hi - nudge(hi)));
                refuse.push(Float(hi));
            } else {
                take.push(Float(hi));
                refuse.push(Float(hi + nudge(hi)));
            }
            // Well outside too: below, above, and 0 where the cell leaves it out.
            refuse.extend([Float(lo - 1.0), Float(hi + 1.0), Float(2.0 * hi + 1.0)]);
            if lo > 0.0 {
                refuse.push(Float(lo / 2.0));
                if zero {
                    take.push(Float(0.0));
                } else {
                    refuse.push(Float(0.0));
                }
            }
            (take, refuse)
        }
    }
}

/// docs/settings.md's "accepted" column is the range the code checks: every edge it
/// names is taken and every value just beyond it refused, by the settings table that
/// the node, `--set` and scenario files all use.
#[test]
fn docs_settings_ranges_are_the_ranges_the_code_accepts() {
    let mut problems = Vec::new();
    for (heading, planner) in [("Planner settings", true), ("Node parameters", false)] {
        let documented = table(heading);
        for info in NodeSettings::parameters().filter(|p| p.planner == planner) {
            let Some(row) = documented.get(info.name) else {
                continue; // docs_settings_lists_every_parameter_... reports it
            };
            let (take, refuse) = probes(info.name, info.kind, &row.accepted);
            for value in take {
                if let Err(e) = NodeSettings::default().set(info.name, &value) {
                    problems.push(format!(
                        "{}: documented {:?}, {value} refused: {e}",
                        info.name, row.accepted
                    ));
                }
            }
            for value in refuse {
                if NodeSettings::default().set(info.name, &value).is_ok() {
                    problems.push(format!(
                        "{}: documented {:?}, {value} taken",
                        info.name, row.accepted
                    ));
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "docs/settings.md's ranges and the code's disagree:\n{}",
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
    let section = common::doc_section("README.md", "Scenario files");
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

/// What one `centroidal plan` run printed and wrote.
#[derive(Clone)]
struct PlanRun {
    phases: usize,
    knots: usize,
    status: String,
    exit: i32,
    /// The last iteration row: its number and its cost.
    last: Option<(String, f64)>,
    /// `--output`'s trajectory.
    trajectory: Option<serde_json::Value>,
}

/// Runs `centroidal plan FILE --set method=sequence --set weight_wrench_rate=A --output
/// T.json` (no alpha_5 `--set` for `None`: the scenario's own). scenarios/README.md's
/// measurements are the paper's sequence's (they chose alpha_5's default).
fn plan_run(file: &std::path::Path, wrench_rate: Option<&str>) -> PlanRun {
    let output = std::env::temp_dir().join(format!(
        "centroidal-docs-{}-{}-{}.json",
        std::process::id(),
        file.file_stem().unwrap().to_string_lossy(),
        wrench_rate.unwrap_or("default")
    ));
    let mut command = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"));
    command.arg("plan").arg(file).arg("--output").arg(&output);
    command.arg("--set").arg("method=sequence");
    if let Some(a) = wrench_rate {
        command.arg("--set").arg(format!("weight_wrench_rate={a}"));
    }
    let out = command.output().unwrap();
    let text =
        String::from_utf8_lossy(&out.stdout).into_owned() + &String::from_utf8_lossy(&out.stderr);
    let name = file.display();
    let first = text
        .lines()
        .find(|l| l.starts_with("plan '"))
        .unwrap_or_else(|| panic!("{name}: no plan line:\n{text}"));
    let count = |what: &str| -> usize {
        let words: Vec<&str> = first.split([' ', ',']).filter(|w| !w.is_empty()).collect();
        let at = words
            .iter()
            .position(|w| *w == what)
            .unwrap_or_else(|| panic!("{name}: no {what} in {first}"));
        words[at - 1].parse().unwrap()
    };
    let status = text
        .lines()
        .find_map(|l| l.strip_prefix("status: "))
        .unwrap_or_else(|| panic!("{name}: no status:\n{text}"))
        .to_string();
    // The iteration rows: number, cost, step, QP ms, IPM iterations, residual.
    let last = text
        .lines()
        .rev()
        .map(|l| l.split_whitespace().collect::<Vec<_>>())
        .find(|c| c.len() == 6 && c[0].parse::<usize>().is_ok())
        .map(|c| (c[0].to_string(), c[1].parse().unwrap()));
    let trajectory = std::fs::read_to_string(&output)
        .ok()
        .map(|t| serde_json::from_str(&t).unwrap());
    let _ = std::fs::remove_file(&output);
    PlanRun {
        phases: count("phases"),
        knots: count("knots"),
        status,
        exit: out.status.code().unwrap_or(-1),
        last,
        trajectory,
    }
}

/// Reversals of the total vertical force between consecutive intervals (each knot but
/// the last holds its interval's wrenches): a rise then a fall, or a fall then a rise,
/// both above 5 N; and the number of triples of intervals looked at.
fn reversals(trajectory: &serde_json::Value) -> (usize, usize) {
    let knots = trajectory["knots"].as_array().unwrap();
    let force: Vec<f64> = knots[..knots.len() - 1]
        .iter()
        .map(|k| {
            k["wrenches"]
                .as_array()
                .unwrap()
                .iter()
                .map(|w| w["force"]["z"].as_f64().unwrap())
                .sum()
        })
        .collect();
    let change: Vec<f64> = force.windows(2).map(|w| w[1] - w[0]).collect();
    let count = change
        .windows(2)
        .filter(|d| d[0].abs() > 5.0 && d[1].abs() > 5.0 && d[0] * d[1] < 0.0)
        .count();
    (count, change.len() - 1)
}

/// Whether `got` is `written` to the digits written.
fn agrees(written: &str, got: f64) -> bool {
    let value: f64 = written.parse().unwrap();
    (got - value).abs() <= last_digit_unit(written)
}

/// Every figure of scenarios/README.md's tables is what the command line gives: the
/// scenarios' knots, phases, contacts and end condition; status, iterations, cost and
/// `capturable` at the default settings; the planner's costs at alpha_5 = 1e-7 and 0
/// (and the Ipopt optima as tests/independent.rs holds them); the alpha_5 table's
/// iterations, costs, changes and force reversals.
#[test]
fn scenarios_readme_is_what_the_cli_gives() {
    use std::collections::HashMap;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(root.join("scenarios/README.md")).unwrap();
    let sections: Vec<&str> = text.split("\n## ").collect();
    let rows = |section: &str| -> Vec<Vec<String>> {
        section
            .lines()
            .filter(|l| l.starts_with("| `") || l.starts_with("| tests/"))
            .map(|l| {
                l.split('|')
                    .map(|c| c.trim().to_string())
                    .filter(|c| !c.is_empty())
                    .collect()
            })
            .collect()
    };
    let section = |heading: &str| -> &str {
        sections
            .iter()
            .find(|s| s.starts_with(heading))
            .unwrap_or_else(|| panic!("scenarios/README.md has no section {heading:?}"))
    };
    // `name.yaml`, `name` or tests/scenarios/`name`: the file.
    let file = |cell: &str| -> std::path::PathBuf {
        let name = cell.split('`').nth(1).unwrap().trim_end_matches(".yaml");
        let folder = if cell.starts_with("tests/") {
            "tests/scenarios"
        } else {
            "scenarios"
        };
        root.join(folder).join(format!("{name}.yaml"))
    };
    let mut runs: HashMap<(std::path::PathBuf, Option<String>), PlanRun> = HashMap::new();
    let mut run = |path: &std::path::Path, a: Option<&str>| -> PlanRun {
        runs.entry((path.to_path_buf(), a.map(str::to_string)))
            .or_insert_with(|| plan_run(path, a))
            .clone()
    };
    let mut shipped: Vec<std::path::PathBuf> = std::fs::read_dir(root.join("scenarios"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "yaml"))
        .collect();
    shipped.sort();
    let mut problems = Vec::new();

    // The first table: scenario, what, knots, contacts (phases), final.
    // A table of every shipped scenario lists each once.
    let every_scenario_once = |table: &[Vec<String>], which: &str| {
        let mut listed: Vec<_> = table.iter().map(|r| file(&r[0])).collect();
        listed.sort();
        assert_eq!(listed, shipped, "{which} lists every shipped scenario once");
    };
    let described = rows(sections[0]);
    every_scenario_once(&described, "the first table");
    for row in &described {
        let path = file(&row[0]);
        let scenario = centroidal_session::Scenario::load(&path).unwrap();
        let r = run(&path, None);
        let (contacts, phases) = row[3].split_once('(').unwrap();
        let contacts: usize = contacts
            .split_whitespace()
            .filter_map(|w| w.parse::<usize>().ok())
            .sum();
        let phases: usize = phases.trim_end_matches(')').parse().unwrap();
        let fixed = scenario.plan.final_condition == 1;
        if row[2] != r.knots.to_string()
            || phases != r.phases
            || contacts != scenario.plan.contacts.len()
            || (row[4] == "fixed, at rest") != fixed
        {
            problems.push(format!(
                "{}: knots {}, contacts {contacts}, phases {phases}, final {:?}; the CLI: {} knots, {} phases; the file: {} contacts, final_condition {}",
                row[0], row[2], row[4], r.knots, r.phases, scenario.plan.contacts.len(),
                scenario.plan.final_condition
            ));
        }
    }

    // Measured: scenario, status, iterations, final cost, capturable.
    let measured = rows(section("Measured\n"));
    every_scenario_once(&measured, "\"Measured\"");
    for row in &measured {
        let path = file(&row[0]);
        let r = run(&path, None);
        let (status, exit) = match row[1].split_once(" (exit ") {
            Some((s, e)) => (s, e.trim_end_matches(')').parse().unwrap()),
            None => (row[1].as_str(), 0),
        };
        let figures_agree = match &r.last {
            _ if row[2] == "-" => r.status != "CONVERGED" && row[3] == "-",
            Some((iterations, cost)) => *iterations == row[2] && agrees(&row[3], *cost),
            None => false,
        };
        if status != r.status || exit != r.exit || !figures_agree {
            problems.push(format!(
                "{}: {} {} {}; the CLI: {} (exit {}), last iteration {:?}",
                row[0], row[1], row[2], row[3], r.status, r.exit, r.last
            ));
        }
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"))
            .arg("capturable")
            .arg(&path)
            .output()
            .unwrap();
        let answer = String::from_utf8_lossy(&out.stdout).trim().to_string();
        if answer != row[4] {
            problems.push(format!("{}: {}; `capturable`: {answer}", row[0], row[4]));
        }
    }

    // Against Ipopt: scenario, Ipopt optimum, planner at 1e-7 (+x%), planner at 0.
    // The alpha_5 table: scenario, then at A = 0 and at A = 1e-6 iterations, cost,
    // reversals; the change between them after the A = 0 ones.
    let independent = std::fs::read_to_string(root.join("tests/independent.rs")).unwrap();
    let literals: Vec<f64> = independent
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
        .filter_map(|w| w.parse().ok())
        .collect();
    let optima = rows(section("Optima with L != 0"));
    let ipopt: Vec<_> = optima
        .iter()
        .filter(|r| r.len() == 4 || r.len() == 3)
        .collect();
    let rate: Vec<_> = optima.iter().filter(|r| r.len() == 8).collect();
    assert!(
        ipopt.len() >= 3 && rate.len() >= 3,
        "both tables: {optima:?}"
    );
    for row in ipopt {
        let path = file(&row[0]);
        if !literals.iter().any(|v| agrees(&row[1], *v)) {
            problems.push(format!(
                "{}: Ipopt {} not in tests/independent.rs",
                row[0], row[1]
            ));
        }
        let (planner, percent) = row[2].split_once(" (").unwrap();
        let percent: f64 = percent.trim_matches(['(', ')', '%', '+']).parse().unwrap();
        let at_1e7 = run(&path, Some("1e-7")).last.clone();
        let at_0 = row
            .get(3)
            .map(|cost| (cost, run(&path, Some("0")).last.clone()));
        let ipopt: f64 = row[1].parse().unwrap();
        let planner_value: f64 = planner.parse().unwrap();
        if !at_1e7.as_ref().is_some_and(|(_, c)| agrees(planner, *c))
            || (100.0 * (planner_value - ipopt) / ipopt - percent).abs() > 1.5e-3
            || at_0
                .as_ref()
                .is_some_and(|(w, l)| !l.as_ref().is_some_and(|(_, c)| agrees(w, *c)))
        {
            problems.push(format!(
                "{}: {} {} {:?}; the CLI at 1e-7 {at_1e7:?}, at 0 {at_0:?}",
                row[0],
                row[1],
                row[2],
                row.get(3)
            ));
        }
    }
    for row in rate {
        let path = file(&row[0]);
        let mut got = Vec::new();
        // Iterations, cost and reversals: cells 1-3 at A = 0, 4, 5 and 7 at 1e-6.
        for (a, [iterations_cell, cost_cell, reversals_cell]) in [
            ("0", [&row[1], &row[2], &row[3]]),
            ("1e-6", [&row[4], &row[5], &row[7]]),
        ] {
            let r = run(&path, Some(a));
            let (iterations, cost) = r.last.clone().unwrap_or_default();
            let (count, of) = reversals(r.trajectory.as_ref().expect("a trajectory"));
            if *iterations_cell != iterations
                || !agrees(cost_cell, cost)
                || *reversals_cell != format!("{count}/{of}")
            {
                problems.push(format!(
                    "{} at A = {a}: {iterations_cell} iterations, cost {cost_cell}, reversals {reversals_cell}; the CLI: {iterations}, {cost:e}, {count}/{of}",
                    row[0]
                ));
            }
            got.push(cost);
        }
        let change = &row[6];
        let ok = match change.strip_suffix(" abs") {
            Some(abs) => {
                got[0].abs() < 1e-3 && agrees(abs.trim_start_matches('+'), got[1] - got[0])
            }
            None => {
                let percent = change.trim_matches(['+', '%']);
                got[0].abs() >= 1e-3 && agrees(percent, 100.0 * (got[1] - got[0]) / got[0])
            }
        };
        if !ok {
            problems.push(format!(
                "{}: change {change}; the CLI: {} to {}",
                row[0], got[0], got[1]
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "scenarios/README.md and the CLI disagree:\n{}",
        problems.join("\n")
    );
}

/// The keys of the tables under `## {heading}` in docs/cli.md: each row's first cell,
/// one or more backticked names.
fn cli_keys(heading: &str) -> std::collections::BTreeSet<String> {
    let section = common::doc_section("docs/cli.md", heading);
    section
        .lines()
        .filter(|l| l.starts_with("| `"))
        .filter_map(|l| l.split('|').nth(1))
        .filter(|cell| !cell.trim().starts_with("`--")) // a table of options
        .flat_map(|cell| {
            cell.split(',')
                .map(|k| k.trim().trim_matches('`').to_string())
        })
        .collect()
}

/// The fields of a message of msg/ (constants left out).
fn msg_fields(name: &str) -> std::collections::BTreeSet<String> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(root.join("msg").join(format!("{name}.msg")))
        .unwrap()
        .lines()
        .map(|l| l.split('#').next().unwrap().trim())
        .filter(|l| !l.is_empty() && !l.contains('='))
        .map(|l| l.split_whitespace().nth(1).unwrap().to_string())
        .collect()
}

/// docs/cli.md's JSON outputs are what the commands write: `plan --output` holds the
/// fields of CentroidalTrajectory (knots with CentroidalKnot's) and the keys of its
/// table; `capture-region --output` exactly the keys of its table.
#[test]
fn docs_cli_json_keys_are_what_the_cli_writes() {
    use std::collections::BTreeSet;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scenario = root.join("scenarios/capture_double_support.yaml");
    let dir = std::env::temp_dir().join(format!("centroidal-docs-json-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let written = |args: &[&str], file: &str| -> serde_json::Value {
        let path = dir.join(file);
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_centroidal"))
            .args(args)
            .arg(&scenario)
            .arg("--output")
            .arg(&path)
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{args:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap()
    };
    let keys = |v: &serde_json::Value| -> BTreeSet<String> {
        v.as_object().unwrap().keys().cloned().collect()
    };

    let plan = written(&["plan", "--all-iterates"], "trajectory.json");
    let mut documented = msg_fields("CentroidalTrajectory");
    documented.extend(cli_keys("plan"));
    assert_eq!(
        keys(&plan),
        documented,
        "plan --output: the JSON's keys and docs/cli.md's"
    );
    assert_eq!(
        keys(&plan["knots"][0]),
        msg_fields("CentroidalKnot"),
        "plan --output: a knot's keys"
    );
    let iterate = &plan["iterates"][0];
    assert_eq!(
        keys(iterate),
        msg_fields("CentroidalTrajectory"),
        "plan --output: an iterate is a trajectory object"
    );

    let region = written(&["capture-region"], "region.json");
    assert_eq!(
        keys(&region),
        cli_keys("capture-region"),
        "capture-region --output: the JSON's keys and docs/cli.md's"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// A QoS profile in docs/topics.md's words, e.g. "reliable, transient local, keep last 1".
fn qos_words(qos: &ros2_client::QosProfile) -> String {
    use ros2_client::qos::{Durability, History, Reliability};
    let reliability = match qos.reliability {
        Reliability::Reliable { .. } => "reliable",
        Reliability::BestEffort => "best effort",
    };
    let durability = match qos.durability {
        Durability::TransientLocal => "transient local",
        Durability::Volatile => "volatile",
    };
    let history = match qos.history {
        History::KeepLast { depth } => format!("keep last {depth}"),
        History::KeepAll => "keep all".into(),
    };
    format!("{reliability}, {durability}, {history}")
}

/// docs/topics.md's topic table is the node's: the same topics, each with the message
/// type, direction (and the parameter that enables it) and QoS the node creates it with.
#[test]
fn docs_topics_table_is_the_nodes_topics() {
    use centroidal_ros::graph::{node_topics, Direction};
    let section = common::doc_section("docs/topics.md", "Topics");
    let mut documented = BTreeMap::new();
    for line in section.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        assert!(cells.len() >= 6, "topic, type, direction, QoS: {line}");
        let name = cells[1].trim_matches('`').to_string();
        let row = (
            cells[2].trim_matches('`').to_string(),
            cells[3].to_string(),
            cells[4].to_string(),
        );
        assert!(
            documented.insert(name.clone(), row).is_none(),
            "{name} twice"
        );
    }
    let parameters: Vec<&str> = NodeSettings::parameters().map(|p| p.name).collect();
    let mut problems = Vec::new();
    for topic in &node_topics() {
        let Some((kind, direction, qos)) = documented.remove(topic.name) else {
            problems.push(format!("{}: not in the table", topic.name));
            continue;
        };
        let code_kind = format!("{}/{}", topic.package, topic.message);
        if kind != code_kind {
            problems.push(format!(
                "{}: documented type {kind}, the node's {code_kind}",
                topic.name
            ));
        }
        let way = match topic.direction {
            Direction::In => "in",
            Direction::Out => "out",
        };
        let (documented_way, condition) = direction
            .split_once(", ")
            .map_or((direction.as_str(), None), |(w, c)| (w, Some(c)));
        if documented_way != way {
            problems.push(format!(
                "{}: documented direction {documented_way}, the node's {way}",
                topic.name
            ));
        }
        match (topic.only_with, condition) {
            (None, None) => {}
            (Some(p), Some(c)) if c.starts_with(&format!("with `{p}`")) => {
                assert!(parameters.contains(&p), "{p}: not a node parameter");
            }
            (only_with, _) => problems.push(format!(
                "{}: documented condition {condition:?}, the node's parameter {only_with:?}",
                topic.name
            )),
        }
        let code_qos = qos_words(&topic.qos);
        if qos != code_qos {
            problems.push(format!(
                "{}: documented QoS {qos:?}, the node's {code_qos:?}",
                topic.name
            ));
        }
    }
    for name in documented.keys() {
        problems.push(format!("{name}: in the table but not a topic of the node"));
    }
    assert!(
        problems.is_empty(),
        "docs/topics.md and the node's topics (crates/ros/src/graph.rs) disagree:\n{}",
        problems.join("\n")
    );
}
