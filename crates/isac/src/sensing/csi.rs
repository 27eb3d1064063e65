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

/// One propagation path between an AP and the target, one way, as a ray tracer gives it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PropagationPath {
    /// τ_p, the one-way delay, s.
    pub delay_s: f64,
    /// g_p, the complex amplitude gain at the carrier (its phase included; |g| = λ/(4πd) for a
    /// free-space path of length d), dimensionless.
    pub gain: Complex64,
    /// φ_p, the azimuth of the path's direction at the AP (towards where it arrives from), in
    /// the plane's frame, rad (read only with an array).
    pub azimuth_rad: f64,
}

impl Sensor {
    /// The CSI of the monostatic echo of a point target reached over `paths` (docs/csi.md):
    ///
    /// `Y[m, k, l] = C · H_0(f_k) · H_m(f_k) · e^{j2π f_D l T} + CN(0, σ²)`,
    /// `H_m(f) = Σ_p g_p e^{−j2π f τ_p} e^{jθ_m(φ_p − ψ)}`, `C = √K_radar · (4π/λ)²`,
    ///
    /// with f_k the layout's offsets from the carrier, θ_m the array's steering phase (0
    /// without angles), ψ = `axis_rad`, K_radar = P G_t G_r σ_rcs λ²/(4π)³ of the link budget
    /// (so that one free-space path of length d gives the radar equation's amplitude and the
    /// delay 2d/c), f_D = `doppler_hz` and T the symbols' spacing. The echo goes out from
    /// antenna 0 and returns over the same paths (reciprocity) to every antenna; the target is
    /// a point with the scenario's RCS; the AP's static clutter echoes are not in it. With
    /// `rng` the noise is drawn, else the echo is noise-free.
    pub fn echo_from_paths<R: rand::Rng + ?Sized>(
        &self,
        paths: &[PropagationPath],
        rbs: u32,
        axis_rad: f64,
        doppler_hz: f64,
        rng: Option<&mut R>,
    ) -> Result<Csi> {
        for (i, p) in paths.iter().enumerate() {
            if !(p.delay_s.is_finite() && p.delay_s >= 0.0) {
                return Err(Error::invalid(
                    format!("paths[{i}].delay_s"),
                    p.delay_s,
                    "must be finite and >= 0 (s)",
                ));
            }
            if !(p.gain.re.is_finite() && p.gain.im.is_finite()) {
                return Err(Error::invalid(format!("paths[{i}].gain"), p.gain, "must be finite"));
            }
            if !p.azimuth_rad.is_finite() {
                return Err(Error::invalid(
                    format!("paths[{i}].azimuth_rad"),
                    p.azimuth_rad,
                    "must be finite (rad)",
                ));
            }
        }
        if !(axis_rad.is_finite() && doppler_hz.is_finite()) {
            return Err(Error::invalid(
                "axis_rad, doppler_hz",
                format!("{axis_rad}, {doppler_hz}"),
                "must be finite",
            ));
        }
        let f = self.pilot_frequencies_hz(rbs)?;
        let layout = self.layout(rbs)?;
        let (m_count, l_count) = (self.antennas as usize, layout.symbols as usize);
        let lambda = self.wavelength_m;
        let c = self.link.radar_constant.sqrt() * (4.0 * std::f64::consts::PI / lambda).powi(2);
        let tau = std::f64::consts::TAU;
        // the paths' phasors once: g_p e^{−j2π f_k τ_p} (subcarrier-major) and e^{jθ_m(φ_p − ψ)}
        // (antenna-major); H_m(f_k) = Σ_p of their products
        let np = paths.len();
        let delayed: Vec<Complex64> = f
            .iter()
            .flat_map(|&fk| {
                paths.iter().map(move |p| p.gain * Complex64::from_polar(1.0, -tau * fk * p.delay_s))
            })
            .collect();
        let steering: Vec<Complex64> = (0..m_count)
            .flat_map(|m| {
                paths.iter().map(move |p| match self.array() {
                    Some(a) => Complex64::from_polar(1.0, a.phase(m, p.azimuth_rad - axis_rad)),
                    None => Complex64::new(1.0, 0.0),
                })
            })
            .collect();
        let response = |m: usize, k: usize| -> Complex64 {
            let (d, e) = (&delayed[k * np..(k + 1) * np], &steering[m * np..(m + 1) * np]);
            d.iter().zip(e).map(|(d, e)| d * e).sum()
        };
        let h0: Vec<Complex64> = (0..f.len()).map(|k| response(0, k)).collect();
        let turn: Vec<Complex64> = (0..l_count)
            .map(|l| Complex64::from_polar(1.0, tau * doppler_hz * l as f64 * self.symbol_s))
            .collect();
        let mut y = Vec::with_capacity(m_count * f.len() * l_count);
        let mut rng = rng;
        for m in 0..m_count {
            for (k, h) in h0.iter().enumerate() {
                let s = h * response(m, k) * c;
                for t in &turn {
                    let mut v = s * t;
                    if let Some(r) = rng.as_deref_mut() {
                        let z = crate::channel::complex_gaussian(self.link.noise_w, r);
                        v += Complex64::new(z.re, z.im);
                    }
                    y.push(v);
                }
            }
        }
        Ok(Csi {
            y,
            antennas: m_count,
            subcarriers: f.len(),
            symbols: layout.symbols,
            noise_w: self.link.noise_w,
        })
    }
}
