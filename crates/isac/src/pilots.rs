//! Pilot layouts (docs/beyond.md): where the R = 168·r pilot REs of an AP with r RBs sit on the
//! carrier. Counted in REs the throughput loss (eq. 8) does not depend on the layout; the delay
//! resolution does.
//!
//! A layout is `n` subcarriers spaced `s` subcarriers apart, each carrying `L` pilot symbols
//! of the sensing slot:
//! - **contiguous** (the paper's): r whole RBs, n = 12·r, s = 1, L = 14;
//! - **comb**: n = R/L subcarriers spread evenly over the N_sc subcarriers of the carrier,
//!   s = ⌊N_sc / n⌋ (as NR PRS comb patterns).
//!
//! The APs of one subset use disjoint REs (other comb offsets or symbols), as the paper's APs
//! use disjoint RBs; [`PilotLayout::capacity`] counts how many fit. Both the world (which
//! samples the echo on these subcarriers) and the edge server (whose ToA weights depend on the
//! layout's RMS bandwidth) use this module.

use crate::error::{Error, Result};
use crate::params::{FrameParams, PilotKind};
use crate::units::SPEED_OF_LIGHT;

/// The pilot REs of one sensing AP in one sensing occasion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotLayout {
    /// n, pilot subcarriers.
    pub subcarriers: u32,
    /// s, spacing between consecutive pilot subcarriers, in subcarriers.
    pub spacing: u32,
    /// L, pilot symbols on each pilot subcarrier.
    pub symbols: u32,
    /// Index of the first pilot subcarrier on the carrier (0-based; the layout is centred).
    pub first: u32,
    /// N_sc, subcarriers of the carrier.
    pub carrier_subcarriers: u32,
    /// Δf, subcarrier spacing, Hz.
    pub subcarrier_spacing_hz: f64,
}

impl PilotLayout {
    /// The layout of `kind` (comb with `comb_symbols` = L) for `rbs` RBs of `frame`'s grid.
    pub fn new(
        kind: PilotKind,
        comb_symbols: u32,
        rbs: u32,
        frame: &FrameParams,
        subcarrier_spacing_hz: f64,
    ) -> Result<PilotLayout> {
        let carrier = frame.n_rb.saturating_mul(frame.subcarriers_per_rb);
        if rbs == 0 || rbs > frame.n_rb {
            return Err(Error::invalid(
                "method.rbs_per_ap",
                rbs,
                format!("an AP's pilots take 1..={} RBs of the carrier", frame.n_rb),
            ));
        }
        let (subcarriers, spacing, symbols) = match kind {
            PilotKind::Contiguous => (rbs * frame.subcarriers_per_rb, 1, frame.symbols_per_rb),
            PilotKind::Comb => {
                let l = comb_symbols;
                let res = u64::from(rbs) * u64::from(frame.res_per_rb());
                if l == 0 || l > frame.symbols_per_rb {
                    return Err(Error::invalid(
                        "sensing.comb_symbols",
                        l,
                        format!("must lie in 1..={} (the symbols of the sensing slot)", frame.symbols_per_rb),
                    ));
                }
                if !res.is_multiple_of(u64::from(l)) {
                    return Err(Error::invalid(
                        "sensing.comb_symbols",
                        l,
                        format!("L must divide the R = {res} pilot REs of an AP ({rbs} RB(s))"),
                    ));
                }
                let n = res / u64::from(l);
                if n > u64::from(carrier) {
                    return Err(Error::invalid(
                        "sensing.comb_symbols",
                        l,
                        format!(
                            "a comb of R/L = {n} subcarriers does not fit the carrier's {carrier} subcarriers \
                             ({rbs} RB(s) of pilots per AP)"
                        ),
                    ));
                }
                // n ≤ carrier, so n fits in u32 and the spacing is at least 1
                let n = n as u32;
                (n, carrier / n, l)
            }
        };
        let span = (subcarriers - 1) * spacing + 1;
        Ok(PilotLayout {
            subcarriers,
            spacing,
            symbols,
            first: (carrier - span) / 2,
            carrier_subcarriers: carrier,
            subcarrier_spacing_hz,
        })
    }

    /// R, pilot REs of the layout (n·L).
    pub fn res(&self) -> u64 {
        u64::from(self.subcarriers) * u64::from(self.symbols)
    }

    /// f_i, offset of the i-th pilot subcarrier from the carrier centre, Hz.
    pub fn frequency_hz(&self, i: u32) -> f64 {
        let k = f64::from(self.first) + f64::from(i) * f64::from(self.spacing);
        (k - (f64::from(self.carrier_subcarriers) - 1.0) / 2.0) * self.subcarrier_spacing_hz
    }

    /// s·Δf, the frequency step of the pilot subcarriers, Hz.
    pub fn step_hz(&self) -> f64 {
        f64::from(self.spacing) * self.subcarrier_spacing_hz
    }

    /// S_f = Σ_k L_k (f_k − f̄)² = L (sΔf)² n (n² − 1)/12, Hz² (docs/beyond.md).
    pub fn frequency_spread_hz2(&self) -> f64 {
        let n = f64::from(self.subcarriers);
        f64::from(self.symbols) * self.step_hz().powi(2) * n * (n * n - 1.0) / 12.0
    }

    /// β, the RMS bandwidth √(S_f / R) = sΔf √((n² − 1)/12), Hz.
    pub fn rms_bandwidth_hz(&self) -> f64 {
        let n = f64::from(self.subcarriers);
        self.step_hz() * ((n * n - 1.0) / 12.0).sqrt()
    }

    /// The period of the delay spectrum, 1/(sΔf), s: delays are unambiguous within it.
    pub fn unambiguous_delay_s(&self) -> f64 {
        1.0 / self.step_hz()
    }

    /// The unambiguous (round-trip) range c/(2sΔf), m.
    pub fn unambiguous_range_m(&self) -> f64 {
        SPEED_OF_LIGHT * self.unambiguous_delay_s() / 2.0
    }

    /// The width of the main lobe of the delay spectrum between its first nulls, 2/(n s Δf), s.
    pub fn main_lobe_s(&self) -> f64 {
        2.0 / (f64::from(self.subcarriers) * self.step_hz())
    }

    /// How many APs of one subset can have this layout on disjoint REs of one slot: whole RBs
    /// side by side (contiguous), or s comb offsets times ⌊14/L⌋ groups of symbols (comb).
    pub fn capacity(&self, frame: &FrameParams) -> u64 {
        if self.spacing == 1 && self.symbols == frame.symbols_per_rb {
            u64::from(self.carrier_subcarriers / self.subcarriers)
        } else {
            u64::from(self.spacing) * u64::from(frame.symbols_per_rb / self.symbols)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn layout(kind: PilotKind, l: u32, rbs: u32) -> Result<PilotLayout> {
        PilotLayout::new(kind, l, rbs, &FrameParams::default(), 15e3)
    }

    #[test]
    fn the_layouts_of_one_rb_have_their_tabulated_bandwidths_and_ranges() {
        // contiguous: 12 subcarriers × 14 symbols per RB, 10 km unambiguous
        let c = layout(PilotKind::Contiguous, 1, 1).unwrap();
        assert_eq!((c.subcarriers, c.spacing, c.symbols, c.res()), (12, 1, 14, 168));
        assert!((c.unambiguous_range_m() / 1e4 - 1.0).abs() < 1e-3, "{}", c.unambiguous_range_m());
        // β ≈ 52 kHz for one RB
        assert!((c.rms_bandwidth_hz() - 51_781.0).abs() < 1.0, "{}", c.rms_bandwidth_hz());
        // comb L = 1: 168 subcarriers spaced 7 apart, 1.43 km, β ≈ 5 MHz
        let comb = layout(PilotKind::Comb, 1, 1).unwrap();
        assert_eq!((comb.subcarriers, comb.spacing, comb.symbols, comb.res()), (168, 7, 1, 168));
        assert!((comb.unambiguous_range_m() - 1427.6).abs() < 0.1, "{}", comb.unambiguous_range_m());
        assert!((comb.rms_bandwidth_hz() / 5.092e6 - 1.0).abs() < 1e-3, "{}", comb.rms_bandwidth_hz());
        // comb L = 14: 12 subcarriers spaced 106 apart, 94 m
        let sparse = layout(PilotKind::Comb, 14, 1).unwrap();
        assert_eq!((sparse.subcarriers, sparse.spacing), (12, 106));
        assert!((sparse.unambiguous_range_m() - 94.3).abs() < 0.1);
        // every layout stays on the carrier, centred
        for l in [c, comb, sparse] {
            let last = l.first + (l.subcarriers - 1) * l.spacing;
            assert!(last < l.carrier_subcarriers);
            assert!((l.frequency_hz(0) + l.frequency_hz(l.subcarriers - 1)).abs() <= 15e3 * l.spacing as f64);
        }
    }

    #[test]
    fn the_frequency_spread_is_the_sum_it_stands_for() {
        for (kind, l, rbs) in
            [(PilotKind::Contiguous, 1, 3), (PilotKind::Comb, 1, 2), (PilotKind::Comb, 7, 1)]
        {
            let p = layout(kind, l, rbs).unwrap();
            let f: Vec<f64> = (0..p.subcarriers).map(|i| p.frequency_hz(i)).collect();
            let mean = f.iter().sum::<f64>() / f.len() as f64;
            let direct: f64 = f.iter().map(|x| p.symbols as f64 * (x - mean).powi(2)).sum();
            assert!((direct / p.frequency_spread_hz2() - 1.0).abs() < 1e-12);
            let beta2 = p.frequency_spread_hz2() / p.res() as f64;
            assert!((beta2.sqrt() / p.rms_bandwidth_hz() - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn layouts_that_do_not_exist_are_errors_naming_the_parameter() {
        let name = |r: Result<PilotLayout>| match r {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("{other:?}"),
        };
        assert_eq!(name(layout(PilotKind::Comb, 0, 1)), "sensing.comb_symbols");
        assert_eq!(name(layout(PilotKind::Comb, 15, 1)), "sensing.comb_symbols");
        assert_eq!(name(layout(PilotKind::Comb, 5, 1)), "sensing.comb_symbols"); // 5 ∤ 168
        // R/L subcarriers beyond the carrier: 106 RBs of REs on one symbol each
        assert_eq!(name(layout(PilotKind::Comb, 1, 106)), "sensing.comb_symbols");
        assert_eq!(name(layout(PilotKind::Contiguous, 1, 0)), "method.rbs_per_ap");
        // capacity: 7 offsets × 14 symbol groups for L = 1; 106 RBs side by side
        let f = FrameParams::default();
        assert_eq!(layout(PilotKind::Comb, 1, 1).unwrap().capacity(&f), 98);
        assert_eq!(layout(PilotKind::Comb, 4, 1).unwrap().capacity(&f), (1272 / 42) * 3);
        assert_eq!(layout(PilotKind::Contiguous, 1, 2).unwrap().capacity(&f), 53);
    }
}
