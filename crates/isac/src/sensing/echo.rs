//! The per-subcarrier echo (docs/beyond.md), the measurement behind ToA ranging.
//!
//! On pilot subcarrier k (offset f_k from the carrier centre), symbol l and antenna m, with a
//! known unit-modulus pilot x, `y·x* = a·β_m(f_k)·e^{−j2π f_k τ} + z` with τ = 2d/c (the
//! monostatic round trip), a the echo amplitude of eq. (3) and z ~ CN(0, σ²). The channel is
//! constant over the L symbols of one subcarrier, so `Y_{m,k} = Σ_l y x*` is a sufficient
//! statistic: `L·a·β_m(f_k)·e^{−j2π f_k τ} + CN(0, L σ²)`.
//!
//! - **Flat fading** (the paper's, [`EchoChannel::Flat`]): β_m(f) = α_m, one draw per
//!   antenna and occasion.
//! - **Frequency-selective** ([`EchoChannel::Tdl`]): β_m(f) = Σ_i g_{m,i} e^{−j2π f τ_i}, a
//!   TR 38.901 tapped delay line with τ_1 = 0 the direct echo, g_{m,i} ~ CN(0, p_i) (a LOS tap:
//!   √p_i with a uniform phase), independent across antennas, redrawn every occasion.
//! - **The factory's link, twice** ([`EchoChannel::TwoWay`], docs/factory.md): β_m(f) =
//!   H_tx(f)·H_m(f) over the link's own clusters; E|β_m|² = 1.
//!
//! [`sample_exact`] draws Y directly (exact in distribution, O(M·n) for n pilot subcarriers),
//! together with the energy Σ|y|² that RSS needs: `Σ|y|² = Σ_{m,k} |Y_{m,k}|²/L + σ²·Γ(M n (L−1))`
//! (the energy orthogonal to the per-subcarrier sums is noise only, and independent of them).
//! [`sample_per_re`] draws every RE with random QPSK pilots: the reference, O(M·R).

use crate::channel::tdl::Tap;
use crate::channel::{Fading, complex_gaussian, gamma_unit};
use crate::pilots::PilotLayout;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use rustfft::num_complex::Complex64;
use std::f64::consts::{FRAC_1_SQRT_2, TAU};

/// The channel of the echo across the pilot subcarriers.
#[derive(Debug, Clone, PartialEq)]
pub enum EchoChannel {
    /// β_m(f) = α_m on every subcarrier.
    Flat(Fading),
    /// β_m(f) = Σ_i g_{m,i} e^{−j2π f τ_i}: the taps of a scaled, normalised profile.
    Tdl(Vec<Tap>),
    /// The factory's link crossed twice (docs/factory.md): β_m(f) = H_tx(f)·H_m(f), each a
    /// one-way response Σ_n g_n e^{−j2π f τ_n} over the link's clusters with Rayleigh
    /// coefficients of its own (the AP's transmit element, and receive antenna m), and in LOS
    /// the same specular ray at delay 0 both ways (coherent across the array). The taps are
    /// the link's, drawn per trial ([`crate::channel::inf::Link::taps`]); an empty list is
    /// the marker a sensor carries before a link is given.
    TwoWay(Vec<Tap>),
}

impl Default for EchoChannel {
    /// AWGN: the flat channel of unit gain.
    fn default() -> Self {
        EchoChannel::Flat(Fading::Awgn)
    }
}

/// What sampling the echo of one layout needs, computed once: the pilot frequencies and, for a
/// tapped delay line, the taps' phases on them.
#[derive(Debug, Clone)]
pub struct PilotTables {
    /// The layout.
    pub layout: PilotLayout,
    /// f_i, Hz.
    pub frequencies_hz: Vec<f64>,
    /// `e^{−j2π f_i τ_t}` for tap t (row) and subcarrier i (column); empty for flat fading.
    tap_phases: Vec<Complex64>,
}

impl PilotTables {
    /// The tables of `layout` for `channel`.
    pub fn new(layout: PilotLayout, channel: &EchoChannel) -> Self {
        let frequencies_hz: Vec<f64> = (0..layout.subcarriers).map(|i| layout.frequency_hz(i)).collect();
        let tap_phases = match channel {
            // the factory's taps differ per link: their phases are computed per echo
            EchoChannel::Flat(_) | EchoChannel::TwoWay(_) => Vec::new(),
            EchoChannel::Tdl(taps) => taps
                .iter()
                .flat_map(|t| {
                    frequencies_hz.iter().map(move |f| Complex64::from_polar(1.0, -TAU * f * t.delay_s))
                })
                .collect(),
        };
        PilotTables { layout, frequencies_hz, tap_phases }
    }
}

/// One AP's per-subcarrier echo in one sensing occasion.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Echo {
    /// Y_{m,k}, antenna-major: `y[m * subcarriers + k]`.
    pub y: Vec<Complex64>,
    /// M, antennas.
    pub antennas: usize,
    /// n, pilot subcarriers.
    pub subcarriers: usize,
    /// L, pilot symbols per subcarrier.
    pub symbols: u32,
    /// Σ|y|² − Σ|Y|²/L: the received energy orthogonal to the per-subcarrier sums, W.
    pub residual_energy: f64,
    /// (1/(M n)) Σ_{m,k} |β_m(f_k)|², the channel's power gain over the pilots (1 under AWGN).
    pub channel_gain: f64,
    /// The echo symbol by symbol (`sensing.doppler`): `symbol_y[(m·n + k)·L + l]` = y x* of
    /// antenna m, subcarrier k, symbol l; empty when the symbols are summed as drawn.
    pub symbol_y: Vec<Complex64>,
    /// Σ|y|² over every RE of [`Echo::symbol_y`], W (with the symbols kept apart).
    symbol_energy: f64,
    /// `e^{−j2π f_k τ}`, the direct echo's phase on each subcarrier (a buffer).
    delay_phase: Vec<Complex64>,
    /// β_m(f_k) of the antenna being drawn (a buffer).
    response: Vec<Complex64>,
    /// `e^{jθ_m}`, the array's steering phase of each antenna on the coherent part of the
    /// channel ([`Echo::steer`]); empty: no steering (the range-only rangings).
    steering: Vec<Complex64>,
    /// The uniform phases of the specular parts, drawn at antenna 0 and common to all.
    specular_phases: Vec<f64>,
    /// `e^{−j2π f_k τ_c}` of the two-way channel's taps (tap-major), a buffer.
    cluster_phases: Vec<Complex64>,
    /// H_tx(f_k) of the two-way channel, drawn at antenna 0, a buffer.
    tx_response: Vec<Complex64>,
}

impl Echo {
    /// Puts the steering phases θ_m (rad, one per antenna) on the coherent part of the next
    /// echoes (docs/angles.md): all of it under AWGN, the specular part under Rician fading (one
    /// uniform phase common to all antennas, drawn at antenna 0, times e^{jθ_m}) and the
    /// specular tap of a TDL-D/E line; the diffuse parts stay independent across antennas.
    /// Every antenna's |β_m(f)|² keeps its law (the steering rotates a specular part whose
    /// phase is uniform anyway), so the RSS statistic Σ|y|² is drawn from the same
    /// distribution as without steering.
    pub fn steer(&mut self, phases: impl IntoIterator<Item = f64>) {
        self.steering.clear();
        self.steering.extend(phases.into_iter().map(|t| Complex64::from_polar(1.0, t)));
    }

    /// Removes the steering: every antenna's channel drawn independently (the range-only
    /// rangings, whose statistics do not depend on per-antenna phases).
    pub fn unsteer(&mut self) {
        self.steering.clear();
    }

    /// Σ_{m,k,l} |y|², the received energy of eq. (4), W.
    pub fn energy(&self) -> f64 {
        let l = f64::from(self.symbols);
        self.y.iter().map(|y| y.norm_sqr()).sum::<f64>() / l + self.residual_energy
    }

    /// Antenna m's Y_{m,·}.
    pub fn antenna(&self, m: usize) -> &[Complex64] {
        &self.y[m * self.subcarriers..(m + 1) * self.subcarriers]
    }

    /// Replaces the per-subcarrier statistic by the sums of the kept symbols derotated by a
    /// Doppler shift `f_hz` (Hz) over symbols `t_sym` (s) apart: Y_{m,k} = Σ_l y_{m,k,l}
    /// e^{−j2π f l T}, the coherent sum for an echo of that shift, and the residual energy
    /// Σ|y|² − Σ|Y|²/L. Nothing happens when the symbols were not kept.
    pub fn derotate(&mut self, f_hz: f64, t_sym: f64) {
        let l = self.symbols as usize;
        if self.symbol_y.is_empty() || l == 0 {
            return;
        }
        let turn: Vec<Complex64> =
            (0..l).map(|i| Complex64::from_polar(1.0, -TAU * f_hz * i as f64 * t_sym)).collect();
        self.y.clear();
        for c in self.symbol_y.chunks_exact(l) {
            self.y.push(c.iter().zip(&turn).map(|(y, t)| y * t).sum());
        }
        let coherent = self.y.iter().map(|y| y.norm_sqr()).sum::<f64>() / l as f64;
        self.residual_energy = (self.symbol_energy - coherent).max(0.0);
    }

    /// Loads an echo given symbol by symbol (CSI, [`super::csi`]): `symbols[(m·n + k)·L + l]`
    /// = y x* of antenna m, pilot subcarrier k, symbol l, for `antennas` antennas and `n`
    /// subcarriers of L = `l` symbols (`symbols.len()` = M·n·L, checked by the caller). The
    /// per-subcarrier statistic, the energies and the kept symbols are formed exactly as
    /// [`sample_symbols`] forms them from the REs it draws, in the same order, so that an echo
    /// drawn by the world and loaded back is the same echo, bit for bit. The channel's gain,
    /// which only the world knows, is left at 0.
    pub fn load_symbols(&mut self, symbols: &[Complex64], antennas: usize, n: usize, l: u32) {
        self.antennas = antennas;
        self.subcarriers = n;
        self.symbols = l;
        self.y.clear();
        self.symbol_y.clear();
        self.symbol_y.extend_from_slice(symbols);
        let mut energy = 0.0;
        for c in symbols.chunks_exact(l as usize) {
            let mut sum = Complex64::new(0.0, 0.0);
            for y in c {
                energy += y.norm_sqr();
                sum += y;
            }
            self.y.push(sum);
        }
        self.symbol_energy = energy;
        let coherent = self.y.iter().map(|y| y.norm_sqr()).sum::<f64>() / f64::from(l);
        self.residual_energy = (energy - coherent).max(0.0);
        self.channel_gain = 0.0;
    }

    /// Sizes the buffers and computes the direct echo's phases for delay `tau_s`.
    fn prepare(&mut self, tables: &PilotTables, antennas: usize, tau_s: f64) {
        let n = tables.frequencies_hz.len();
        self.antennas = antennas;
        self.subcarriers = n;
        self.symbols = tables.layout.symbols;
        self.symbol_y.clear();
        self.y.clear();
        self.y.reserve(antennas * n);
        self.delay_phase.clear();
        push_delay_phases(&mut self.delay_phase, tables, tau_s);
        self.response.resize(n, Complex64::new(0.0, 0.0));
    }

    /// Draws β_m(f_k) of antenna `m` into `self.response` (constant for flat fading) and
    /// returns Σ_k |β_m(f_k)|². With steering, the specular phases are drawn at antenna 0.
    fn draw_response<R: Rng + ?Sized>(
        &mut self,
        tables: &PilotTables,
        channel: &EchoChannel,
        m: usize,
        rng: &mut R,
    ) -> f64 {
        let n = self.subcarriers;
        let steer = self.steering.get(m).copied();
        if steer.is_some() && m == 0 {
            self.specular_phases.clear();
        }
        match channel {
            EchoChannel::Flat(fading) => {
                let alpha = match (steer, *fading) {
                    // no steering, or no coherent part to steer: the antenna's own draw
                    (None, _) | (Some(_), Fading::Rayleigh) => {
                        let a = fading.sample(rng);
                        Complex64::new(a.re, a.im)
                    }
                    (Some(e), Fading::Awgn) => e,
                    (Some(e), Fading::Rician { k_factor }) => {
                        if m == 0 {
                            self.specular_phases.push(TAU * rng.random::<f64>());
                        }
                        let (los, sigma) = Fading::rician_parts(k_factor);
                        let z = complex_gaussian(1.0, rng);
                        Complex64::from_polar(los, self.specular_phases[0]) * e
                            + Complex64::new(sigma * z.re, sigma * z.im)
                    }
                };
                self.response.fill(alpha);
                n as f64 * alpha.norm_sqr()
            }
            EchoChannel::TwoWay(taps) => {
                if m == 0 {
                    self.prepare_two_way(tables, taps, rng);
                }
                // H_m: the receive antenna's own Rayleigh coefficients on the same clusters, the
                // specular ray with a phase common to the array (times the steering)
                if m == 0 && steer.is_some() {
                    self.specular_phases.push(TAU * rng.random::<f64>());
                }
                self.response.fill(Complex64::new(0.0, 0.0));
                for (t, tap) in taps.iter().enumerate() {
                    let g = if tap.specular {
                        match steer {
                            None => Complex64::from_polar(tap.amplitude, TAU * rng.random::<f64>()),
                            Some(e) => Complex64::from_polar(tap.amplitude, self.specular_phases[0]) * e,
                        }
                    } else {
                        rayleigh(tap.amplitude, rng)
                    };
                    let phases = &self.cluster_phases[t * n..(t + 1) * n];
                    for (b, p) in self.response.iter_mut().zip(phases) {
                        *b += g * p;
                    }
                }
                for (b, h) in self.response.iter_mut().zip(&self.tx_response) {
                    *b *= h;
                }
                self.response.iter().map(|b| b.norm_sqr()).sum()
            }
            EchoChannel::Tdl(taps) => {
                self.response.fill(Complex64::new(0.0, 0.0));
                let mut specular = 0;
                for (t, tap) in taps.iter().enumerate() {
                    let g = if tap.specular {
                        match steer {
                            None => Complex64::from_polar(tap.amplitude, TAU * rng.random::<f64>()),
                            Some(e) => {
                                if m == 0 {
                                    self.specular_phases.push(TAU * rng.random::<f64>());
                                }
                                specular += 1;
                                Complex64::from_polar(tap.amplitude, self.specular_phases[specular - 1]) * e
                            }
                        }
                    } else {
                        rayleigh(tap.amplitude, rng)
                    };
                    let phases = &tables.tap_phases[t * n..(t + 1) * n];
                    for (b, p) in self.response.iter_mut().zip(phases) {
                        *b += g * p;
                    }
                }
                self.response.iter().map(|b| b.norm_sqr()).sum()
            }
        }
    }
}

impl Echo {
    /// The two-way channel's per-echo part, drawn at antenna 0: its taps' phases on the pilots
    /// and H_tx, the response from the AP's transmit element (Rayleigh coefficients of its own,
    /// the specular ray with a uniform phase).
    fn prepare_two_way<R: Rng + ?Sized>(&mut self, tables: &PilotTables, taps: &[Tap], rng: &mut R) {
        let n = self.subcarriers;
        self.cluster_phases.clear();
        for tap in taps {
            push_delay_phases(&mut self.cluster_phases, tables, tap.delay_s);
        }
        self.tx_response.clear();
        self.tx_response.resize(n, Complex64::new(0.0, 0.0));
        for (t, tap) in taps.iter().enumerate() {
            let g = if tap.specular {
                Complex64::from_polar(tap.amplitude, TAU * rng.random::<f64>())
            } else {
                rayleigh(tap.amplitude, rng)
            };
            let phases = &self.cluster_phases[t * n..(t + 1) * n];
            for (b, p) in self.tx_response.iter_mut().zip(phases) {
                *b += g * p;
            }
        }
    }
}

/// Appends `e^{−j2π f_k τ}` on the pilots of `tables` to `out`: with f_k = f_0 + k sΔf, a
/// phasor recursion anchored exactly every 64 subcarriers (its error stays at the rounding of a
/// few products).
fn push_delay_phases(out: &mut Vec<Complex64>, tables: &PilotTables, tau_s: f64) {
    let step = Complex64::from_polar(1.0, -TAU * tables.layout.step_hz() * tau_s);
    let mut phase = Complex64::new(1.0, 0.0);
    for (k, f) in tables.frequencies_hz.iter().enumerate() {
        if k % 64 == 0 {
            phase = Complex64::from_polar(1.0, -TAU * f * tau_s);
        }
        out.push(phase);
        phase *= step;
    }
}

/// g ~ CN(0, amplitude²): a Rayleigh tap's coefficient.
fn rayleigh<R: Rng + ?Sized>(amplitude: f64, rng: &mut R) -> Complex64 {
    let z = complex_gaussian(1.0, rng);
    Complex64::new(amplitude * z.re, amplitude * z.im)
}

/// What one echo is made of: the target's amplitude and delay, the noise and the antennas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EchoSpec {
    /// a, the echo amplitude of eq. (3), √W.
    pub amplitude: f64,
    /// τ = 2d/c, the round-trip delay, s.
    pub tau_s: f64,
    /// σ², noise power per RE, W.
    pub noise_w: f64,
    /// M, antennas.
    pub antennas: usize,
}

/// The echo `spec` on the pilots of `tables` through `channel`: exact in distribution, drawn
/// per subcarrier.
pub fn sample_exact<R: Rng + ?Sized>(
    echo: &mut Echo,
    tables: &PilotTables,
    channel: &EchoChannel,
    spec: &EchoSpec,
    rng: &mut R,
) {
    let EchoSpec { amplitude, tau_s, noise_w, antennas } = *spec;
    echo.prepare(tables, antennas, tau_s);
    let l = f64::from(tables.layout.symbols);
    let gain = l * amplitude;
    let mut gain_sum = 0.0;
    // CN(0, Lσ²): each part N(0, Lσ²/2), drawn as complex_gaussian draws them
    let sd = (l * noise_w / 2.0).sqrt();
    for m in 0..antennas {
        gain_sum += echo.draw_response(tables, channel, m, rng);
        for (b, d) in echo.response.iter().zip(&echo.delay_phase) {
            let re: f64 = StandardNormal.sample(rng);
            let im: f64 = StandardNormal.sample(rng);
            let s = b * d * gain;
            echo.y.push(Complex64::new(s.re + sd * re, s.im + sd * im));
        }
    }
    let dof = antennas as f64 * echo.subcarriers as f64 * (l - 1.0);
    echo.residual_energy = noise_w * gamma_unit(dof, rng);
    echo.channel_gain = gain_sum / (antennas * echo.subcarriers) as f64;
}

/// The echo `spec` of a target whose Doppler shift is `doppler_hz` (Hz), drawn symbol by symbol
/// (`sensing.doppler`): y_{m,k,l} x* = a·β_m(f_k)·e^{−j2π f_k τ}·e^{j2π f_D l T} + CN(0, σ²) for
/// the L symbols `t_sym` (s) apart of every pilot subcarrier, kept in [`Echo::symbol_y`]; the
/// per-subcarrier statistic is their plain sum (what an AP that ignores the shift would form;
/// [`Echo::derotate`] sums them coherently). The channel is constant over the occasion.
pub fn sample_symbols<R: Rng + ?Sized>(
    echo: &mut Echo,
    tables: &PilotTables,
    channel: &EchoChannel,
    spec: &EchoSpec,
    (doppler_hz, t_sym): (f64, f64),
    rng: &mut R,
) {
    let EchoSpec { amplitude, tau_s, noise_w, antennas } = *spec;
    echo.prepare(tables, antennas, tau_s);
    let l = tables.layout.symbols as usize;
    let turn: Vec<Complex64> =
        (0..l).map(|i| Complex64::from_polar(1.0, TAU * doppler_hz * i as f64 * t_sym)).collect();
    echo.symbol_y.reserve(antennas * echo.subcarriers * l);
    let sd = (noise_w / 2.0).sqrt();
    let (mut gain_sum, mut energy) = (0.0, 0.0);
    for m in 0..antennas {
        gain_sum += echo.draw_response(tables, channel, m, rng);
        for (b, d) in echo.response.iter().zip(&echo.delay_phase) {
            let s = b * d * amplitude;
            let mut sum = Complex64::new(0.0, 0.0);
            for t in &turn {
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                let y = s * t + Complex64::new(sd * re, sd * im);
                energy += y.norm_sqr();
                sum += y;
                echo.symbol_y.push(y);
            }
            echo.y.push(sum);
        }
    }
    echo.symbol_energy = energy;
    let coherent = echo.y.iter().map(|y| y.norm_sqr()).sum::<f64>() / l as f64;
    echo.residual_energy = (energy - coherent).max(0.0);
    echo.channel_gain = gain_sum / (antennas * echo.subcarriers) as f64;
}

/// The reference sampler of [`sample_exact`]'s echo: every RE drawn, with a random QPSK pilot
/// symbol x, and `Y = Σ_l y x*`, `Σ|y|²` summed from the REs. O(M·R).
pub fn sample_per_re<R: Rng + ?Sized>(
    echo: &mut Echo,
    tables: &PilotTables,
    channel: &EchoChannel,
    spec: &EchoSpec,
    rng: &mut R,
) {
    let EchoSpec { amplitude, tau_s, noise_w, antennas } = *spec;
    echo.prepare(tables, antennas, tau_s);
    let mut energy = 0.0;
    let mut gain_sum = 0.0;
    for m in 0..antennas {
        gain_sum += echo.draw_response(tables, channel, m, rng);
        for k in 0..echo.subcarriers {
            let s = echo.response[k] * echo.delay_phase[k] * amplitude;
            let mut sum = Complex64::new(0.0, 0.0);
            for _ in 0..tables.layout.symbols {
                let bits: u8 = rng.random();
                let x = Complex64::new(
                    if bits & 1 == 0 { FRAC_1_SQRT_2 } else { -FRAC_1_SQRT_2 },
                    if bits & 2 == 0 { FRAC_1_SQRT_2 } else { -FRAC_1_SQRT_2 },
                );
                let z = complex_gaussian(noise_w, rng);
                let y = s * x + Complex64::new(z.re, z.im);
                energy += y.norm_sqr();
                sum += y * x.conj();
            }
            echo.y.push(sum);
        }
    }
    let l = f64::from(tables.layout.symbols);
    echo.residual_energy = (energy - echo.y.iter().map(|y| y.norm_sqr()).sum::<f64>() / l).max(0.0);
    echo.channel_gain = gain_sum / (antennas * echo.subcarriers) as f64;
}
