//! The chapters of docs/ that state data the code holds: the TDL tables of docs/multipath.md.

use isac::channel::tdl::table;
use isac::params::TdlProfile;
use std::path::Path;

#[test]
fn the_tdl_tables_of_the_docs_are_the_code_s() {
    let doc = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/multipath.md"))
        .expect("docs/multipath.md");
    for (letter, profile) in [
        ("A", TdlProfile::A),
        ("B", TdlProfile::B),
        ("C", TdlProfile::C),
        ("D", TdlProfile::D),
        ("E", TdlProfile::E),
    ] {
        let heading = format!("## TDL-{letter}\n");
        let at = doc.find(&heading).unwrap_or_else(|| panic!("no section {heading}"));
        let rows: Vec<&str> = doc[at + heading.len()..]
            .lines()
            .skip_while(|l| !l.starts_with("|---"))
            .skip(1)
            .take_while(|l| l.starts_with('|'))
            .collect();
        let expected: Vec<String> = table(profile)
            .iter()
            .enumerate()
            .map(|(i, &(delay, db, specular))| {
                let kind = if specular { "specular (LOS)" } else { "Rayleigh" };
                format!("| {} | {delay} | {db} | {kind} |", i + 1)
            })
            .collect();
        assert_eq!(rows, expected, "TDL-{letter}");
    }
}
