//! docs/parameters.md lists every scenario parameter of the schema with its default.

use std::path::Path;

/// The default as the table writes it: the TOML value in backticks, or "absent" for the
/// optional parameters.
fn cell(value: &Option<toml::Value>) -> String {
    match value {
        Some(v) => format!("`{v}`"),
        None => "absent".to_string(),
    }
}

#[test]
fn the_parameter_table_lists_every_key_of_the_schema_with_its_default() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/parameters.md"))
        .expect("docs/parameters.md");
    let params = isac_study::experiment::parameters();
    assert!(params.len() > 40, "{} parameters", params.len());
    let mut missing = Vec::new();
    for (path, default) in &params {
        let row = format!("| `{path}` | {} |", cell(default));
        if !doc.lines().any(|l| l.starts_with(&row)) {
            missing.push(row);
        }
    }
    // and no row names a parameter the schema does not have
    let known: Vec<String> = params.iter().map(|(p, _)| format!("| `{p}` |")).collect();
    let stale: Vec<&str> = doc
        .lines()
        .filter(|l| l.starts_with("| `") && l.contains('.'))
        .filter(|l| !known.iter().any(|k| l.starts_with(k.as_str())))
        .collect();
    assert!(
        missing.is_empty() && stale.is_empty(),
        "missing rows:\n{}\nstale rows:\n{}",
        missing.join("\n"),
        stale.join("\n")
    );
}

#[test]
#[ignore = "prints the rows the table needs (cargo test -- --ignored --nocapture)"]
fn print_the_rows() {
    for (path, default) in isac_study::experiment::parameters() {
        println!("| `{path}` | {} |", cell(&default));
    }
}
