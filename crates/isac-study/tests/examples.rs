//! Every experiment file the repository ships (examples/ and configs/) parses and resolves.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac_study::experiment::Experiment;
use std::path::Path;

#[test]
fn every_shipped_experiment_file_parses() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mut seen = 0;
    for dir in ["examples", "configs"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let text = std::fs::read_to_string(&path).unwrap();
                let exp = Experiment::parse(&text, &path.display().to_string())
                    .unwrap_or_else(|e| panic!("{}: {e:#}", path.display()));
                assert!(!exp.points.is_empty(), "{}", path.display());
                seen += 1;
            }
        }
    }
    assert!(seen >= 13, "{seen} files");
}
