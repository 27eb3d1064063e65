//! Fuzzes the experiment-file parser and validator: any text either resolves to an
//! experiment whose every point validated, or is rejected with an error message; no panic,
//! no hang.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    match isac_study::experiment::Experiment::parse(text, "fuzz input") {
        Ok(exp) => {
            for p in &exp.points {
                assert!(p.scenario.validate().is_ok());
                assert!(p.j_max >= 1);
            }
        }
        Err(e) => assert!(!format!("{e:#}").is_empty()),
    }
});
