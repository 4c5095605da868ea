//! docs/settings.md lists every setting of `SimConfig::default()` by dotted path, with its default value and, for a number, the bounds validation enforces, so the document cannot drift from the code.

use std::collections::BTreeMap;

use serde_json::Value;
use uavsim::validate::bound;
use uavsim::SimConfig;

/// (path, default, allowed) of each row of the settings table.
fn table() -> BTreeMap<String, (String, String)> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/settings.md");
    let text = std::fs::read_to_string(path).expect("docs/settings.md");
    let mut rows = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<String> = line
            .trim_matches('|')
            .split(" | ")
            .map(|c| c.trim().to_string())
            .collect();
        assert!(cells.len() >= 4, "row {line:?}");
        let name = cells[0].trim_matches('`').to_string();
        let dup = rows.insert(name.clone(), (cells[1].clone(), cells[2].clone()));
        assert!(dup.is_none(), "{name} listed twice");
    }
    rows
}

fn leaves(v: &Value, prefix: &str, out: &mut Vec<(String, Value)>) {
    if let Value::Object(m) = v {
        for (k, x) in m {
            let p = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            leaves(x, &p, out);
        }
    } else {
        out.push((prefix.to_string(), v.clone()));
    }
}

fn number(cell: &str, what: &str) -> f64 {
    cell.trim()
        .parse()
        .unwrap_or_else(|_| panic!("{what}: {cell:?} is not a number"))
}

#[test]
fn every_setting_is_documented_with_its_default_and_bounds() {
    let rows = table();
    let tree: Value = serde_json::from_str(&SimConfig::default().to_json()).unwrap();
    let mut paths = Vec::new();
    leaves(&tree, "", &mut paths);
    for (path, value) in &paths {
        let (default, allowed) = rows
            .get(path)
            .unwrap_or_else(|| panic!("{path} is missing from docs/settings.md"));
        match value {
            Value::Number(n) => {
                assert_eq!(number(default, path), n.as_f64().unwrap(), "{path} default");
                // A range's ends share the range's bound.
                let b = bound(path)
                    .or_else(|| path.rsplit_once('.').and_then(|(head, _)| bound(head)))
                    .unwrap_or_else(|| panic!("{path} has no bound"));
                let inner = allowed
                    .strip_prefix('[')
                    .and_then(|a| a.strip_suffix(']'))
                    .unwrap_or_else(|| panic!("{path}: allowed {allowed:?} is not [min, max]"));
                let (lo, hi) = inner.split_once(',').expect("[min, max]");
                assert_eq!(
                    (number(lo, path), number(hi, path)),
                    (b.min, b.max),
                    "{path} bounds"
                );
            }
            Value::String(s) => {
                assert_eq!(default.trim_matches('`'), s, "{path} default");
                assert!(allowed.contains(&format!("`{s}`")), "{path}: {allowed}");
            }
            Value::Bool(v) => assert_eq!(default, &v.to_string(), "{path} default"),
            other => panic!("{path}: unexpected {other}"),
        }
    }
    for name in rows.keys() {
        assert!(
            paths.iter().any(|(p, _)| p == name),
            "docs/settings.md lists {name}, which is no setting"
        );
    }
}
