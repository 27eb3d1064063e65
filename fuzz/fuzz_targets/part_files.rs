//! Fuzzes reading and merging part files: the input is split at `--part--` lines into up to
//! four part files, each read and verified (end marker, length, SHA-256, header against
//! payload), then merged as `isac merge` merges them. Any input gives merged runs whose every
//! cell holds exactly the trials their headers claim, or an error message; no panic, no hang. The seeds are real
//! part files (and re-signed edits of them), so the fuzzer gets past the checksum.
#![no_main]

use libfuzzer_sys::fuzz_target;
use std::path::PathBuf;

fuzz_target!(|data: &[u8]| {
    if data.len() > 1 << 20 {
        return;
    }
    let mut chunks: Vec<&[u8]> = Vec::new();
    let mut rest = data;
    while chunks.len() < 3 {
        let Some(at) = rest.windows(10).position(|w| w == b"\n--part--\n") else { break };
        chunks.push(&rest[..at]);
        rest = &rest[at + 10..];
    }
    chunks.push(rest);
    let read: Vec<_> = chunks
        .iter()
        .enumerate()
        .map(|(i, bytes)| {
            let name = format!("part{i}");
            let part = isac_study::parts::from_bytes(bytes, &name);
            (PathBuf::from(name), part)
        })
        .collect();
    match isac_study::execute::merge_read(read) {
        Ok(runs) => {
            for run in runs {
                for o in &run.outcomes {
                    for c in &o.cells {
                        assert_eq!(c.error.n, run.trials, "a merged cell holds the claimed trials");
                    }
                }
                assert!(run.csv(None).is_ok());
            }
        }
        Err(e) => assert!(!format!("{e:#}").is_empty()),
    }
});
