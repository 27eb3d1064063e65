//! CSI in: the AP's sensing as a component (docs/csi.md).
//!
//! An AP that has received the echo of its own pilots holds, on each receive antenna m, pilot
//! subcarrier k and pilot symbol l of its layout, the RE with the pilot symbol removed,
//! `Y[m, k, l] = y x*` (eq. 2 per RE, |x| = 1): under the model, `a·β_m(f_k)·e^{−j2π f_k τ}`
//! (times `e^{j2π f_D l T}` for a moving target) plus CN(0, σ²) noise. [`Csi`] is that array
//! with its noise variance σ² per RE (W); [`Sensor::sense_csi`] returns the report the AP would
//! send from it: the RSS range of eqs. (4)-(5), the ToA range of the scenario's delay estimator
//! with its bandwidth (from which the edge server takes the variance), the bearing (arrays), the
//! range rate (`sensing.doppler`) and the echo's features — the code the simulated world runs on
//! its own echoes, so that the world's echo handed out as CSI (`sensing.sampler = "symbols"`,
//! [`super::SimulatedWorld::keep_echoes`]) and sensed again gives its report bit for bit.

use super::{EchoScratch, Sensor};
use crate::error::{Error, Result};
use crate::report::RangeReport;
pub use rustfft::num_complex::Complex64;

/// One AP's received pilots in one sensing occasion, the pilot symbols removed.
#[derive(Debug, Clone, PartialEq)]
pub struct Csi {
    /// `Y[m, k, l]` at `y[(m·subcarriers + k)·symbols + l]` (antenna-major, then pilot
    /// subcarrier in the layout's order of frequency, then symbol), √W.
    pub y: Vec<Complex64>,
    /// M, receive antennas.
    pub antennas: usize,
    /// n, the layout's pilot subcarriers.
    pub subcarriers: usize,
    /// L, pilot symbols per subcarrier.
    pub symbols: u32,
    /// σ², the noise variance per RE, W.
    pub noise_w: f64,
}

impl Csi {
    /// Checks the array against the shape it claims: M·n·L finite values, a positive finite
    /// σ². Errors name the field (`csi[0, 3, 1]`, `csi.noise_w`).
    pub fn check(&self) -> Result<()> {
        let expected =
            self.antennas.checked_mul(self.subcarriers).and_then(|v| v.checked_mul(self.symbols as usize));
        if expected != Some(self.y.len()) || self.y.is_empty() {
            return Err(Error::invalid(
                "csi.y",
                format!("{} values", self.y.len()),
                format!(
                    "must hold antennas × subcarriers × symbols = {} × {} × {} values (none may be empty)",
                    self.antennas, self.subcarriers, self.symbols
                ),
            ));
        }
        if let Some(i) = self.y.iter().position(|v| !(v.re.is_finite() && v.im.is_finite())) {
            // named by its (antenna, subcarrier, symbol)
            let l = self.symbols as usize;
            let (m, k, s) = (i / (l * self.subcarriers), (i / l) % self.subcarriers, i % l);
            return Err(Error::invalid(format!("csi[{m}, {k}, {s}]"), self.y[i], "must be finite"));
        }
        if !(self.noise_w.is_finite() && self.noise_w > 0.0) {
            return Err(Error::invalid(
                "csi.noise_w",
                self.noise_w,
                "the noise variance per RE must be positive and finite (W)",
            ));
        }
        Ok(())
    }
}

impl Sensor {
    /// This sensor with σ² = `noise_w` per RE (W): the RSS estimate of eq. (4) subtracts it,
    /// the floor stays at the same multiple of it, and the first-path threshold and the Doppler
    /// and angle bounds use it.
    pub fn with_noise(&self, noise_w: f64) -> Sensor {
        let mut s = self.clone();
        s.floor_w = self.floor_w / self.link.noise_w * noise_w;
        s.link.noise_w = noise_w;
        s.toa.noise_w = noise_w;
        s
    }

    /// The report AP `ap` sends from `csi` received on its layout of `rbs` RBs, its array's
    /// axis at `axis_rad` (rad; the bearing is reported in the plane's frame, as the world
    /// reports it). The shape must be the layout's (M antennas × its pilot subcarriers × its
    /// symbols); a σ² other than the scenario's is taken as given ([`Sensor::with_noise`]).
    /// Nothing but the array, its noise and the scenario enters.
    pub fn sense_csi(
        &self,
        ap: usize,
        csi: &Csi,
        rbs: u32,
        axis_rad: f64,
        scratch: &mut EchoScratch,
    ) -> Result<RangeReport> {
        csi.check()?;
        if !axis_rad.is_finite() {
            return Err(Error::invalid("axis_rad", axis_rad, "must be finite (rad)"));
        }
        if csi.noise_w != self.link.noise_w {
            return self.with_noise(csi.noise_w).sense_csi(ap, csi, rbs, axis_rad, scratch);
        }
        let prepared = self.prepared(rbs)?;
        let layout = &prepared.tables.layout;
        let want = (self.antennas as usize, layout.subcarriers as usize, layout.symbols);
        if (csi.antennas, csi.subcarriers, csi.symbols) != want {
            return Err(Error::invalid(
                "csi",
                format!("{} × {} × {}", csi.antennas, csi.subcarriers, csi.symbols),
                format!(
                    "the layout of {rbs} RB(s) ({:?} pilots) has {} × {} × {} REs (antennas × pilot subcarriers × \
                     symbols)",
                    self.pilots, want.0, want.1, want.2
                ),
            ));
        }
        scratch.echo.load_symbols(&csi.y, csi.antennas, csi.subcarriers, csi.symbols);
        self.report_from_echo(ap, axis_rad, &prepared, scratch)
    }

    /// f_k, the offsets of the pilot subcarriers of the layout of `rbs` RBs from the carrier's
    /// centre, in the order of [`Csi::y`]'s second axis, Hz.
    pub fn pilot_frequencies_hz(&self, rbs: u32) -> Result<Vec<f64>> {
        Ok(self.prepared(rbs)?.tables.frequencies_hz.clone())
    }
}
