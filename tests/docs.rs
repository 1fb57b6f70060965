//! The settings documented for users (docs/settings.md) are the ones the node declares:
//! the same names in the same table (planner settings, node parameters), with the
//! type and the default the code gives them. A setting added, renamed or given a new
//! default without its documentation fails here.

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
