//! Fuzzes the `localize` report parsers (JSON and CSV) and the edge server behind them: any
//! input gives a finite localization or an error message; no panic, no hang, no NaN.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&first, rest)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(rest) else { return };
    if text.len() > 20_000 {
        return;
    }
    match isac_study::localize::localize_text(text, first & 1 == 1, None) {
        Ok(l) => {
            assert!(l.estimate.is_finite());
            assert!(l.residuals.iter().all(|r| r.residual_m.is_finite() && r.sigma_m.is_finite()));
            assert!(l.next_wgdop_m.is_finite());
        }
        Err(e) => assert!(!format!("{e:#}").is_empty()),
    }
});
