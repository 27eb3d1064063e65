//! The geometry of an AP's M-antenna receive array (docs/angles.md), shared by the world (the
//! steering phases of the echo) and the edge server (the angle information of a candidate).
//!
//! Element m sits at p_m in the array's own frame, whose x axis is the array axis ψ of the AP.
//! A far-field echo from the local direction φ (from the axis, counter-clockwise) reaches
//! element m with the phase `(2π/λ)·p_m·(cos φ, sin φ)` relative to the array's origin:
//! - **ULA** (spacing λ/2): p_m = (−m λ/2, 0), phase `−π m cos φ`: the steering vector `e^{−jπ m cos φ}` of docs/angles.md.
//!   It measures u = cos φ only, so φ and −φ (the mirror about the axis) are the same to it.
//! - **UCA** (M ≥ 3, radius r = λ/(4 sin(π/M)), neighbours λ/2 apart): p_m = r(cos γ_m, sin γ_m)
//!   with γ_m = 2πm/M, phase `(2πr/λ) cos(φ − γ_m)`. No mirror.
//!
//! With an unknown complex gain and circular white noise, the Fisher information of φ from a
//! coherent echo of energy E per antenna (Σ_k L_k |b_k|²) in noise σ² per RE is `E·G(φ)/σ²` with
//! the array's angular information [`ArrayGeometry::angular_information`]:
//! - ULA: `G = 2π² · M(M² − 1)/12 · sin² φ` (the cos φ bound of docs/angles.md over sin² φ);
//! - UCA: `G = (2πr/λ)² · M`, the same in every direction (Σ_m sin²(φ − γ_m) = M/2 for M ≥ 3).

use crate::params::ArrayKind;
use std::f64::consts::{PI, TAU};

/// An AP's receive array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayGeometry {
    /// Linear or circular.
    pub kind: ArrayKind,
    /// M, elements.
    pub elements: u32,
}

impl ArrayGeometry {
    /// The array of `kind` with `elements` antennas.
    pub fn new(kind: ArrayKind, elements: u32) -> Self {
        ArrayGeometry { kind, elements }
    }

    /// 2πr/λ of a UCA: π / (2 sin(π/M)).
    pub fn uca_radius_wavenumbers(&self) -> f64 {
        PI / (2.0 * (PI / f64::from(self.elements)).sin())
    }

    /// The steering phase of element `m` for the local direction `phi` (rad from the axis), rad.
    #[inline]
    pub fn phase(&self, m: usize, phi: f64) -> f64 {
        match self.kind {
            ArrayKind::Ula => -PI * m as f64 * phi.cos(),
            ArrayKind::Uca => {
                let gamma = TAU * m as f64 / f64::from(self.elements);
                self.uca_radius_wavenumbers() * (phi - gamma).cos()
            }
        }
    }

    /// G(φ): the Fisher information of φ per unit coherent SNR (E/σ²), rad⁻² (module docs).
    pub fn angular_information(&self, phi: f64) -> f64 {
        let m = f64::from(self.elements);
        match self.kind {
            ArrayKind::Ula => 2.0 * PI * PI * m * (m * m - 1.0) / 12.0 * phi.sin().powi(2),
            ArrayKind::Uca => self.uca_radius_wavenumbers().powi(2) * m,
        }
    }

    /// Whether a ULA's estimate `u_hat` = cos φ̂ may have aliased to the other endfire: it lies
    /// within `sigmas` standard deviations `std_u` of ±1. With λ/2 spacing the beam scan is
    /// periodic in cos φ with period 2, so u = 1 and u = −1 are the same direction to it, and
    /// noise can carry a peak near one endfire across to the other (a bearing off by about π).
    pub fn may_alias(&self, u_hat: f64, std_u: f64, sigmas: f64) -> bool {
        self.kind == ArrayKind::Ula && 1.0 - u_hat.abs() < sigmas * std_u
    }

    /// Whether the array cannot tell φ from −φ (a ULA).
    pub fn mirrored(&self) -> bool {
        self.kind == ArrayKind::Ula
    }
}

/// `x` wrapped to (−π, π], rad.
#[inline]
pub fn wrap_angle(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y > PI { y - TAU } else { y }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uca_neighbours_are_half_a_wavelength_apart() {
        for m in [3u32, 4, 8, 64] {
            let a = ArrayGeometry::new(ArrayKind::Uca, m);
            // chord between neighbours = 2 r sin(π/M), in wavelengths: (2πr/λ)·2 sin(π/M)/(2π)
            let chord = a.uca_radius_wavenumbers() * 2.0 * (PI / f64::from(m)).sin() / TAU;
            assert!((chord - 0.5).abs() < 1e-12, "M = {m}: {chord}");
        }
    }

    #[test]
    fn angular_information_is_the_curvature_of_the_phases() {
        // G(φ) = 2 Σ_m (∂θ_m/∂φ − mean)²: the Fisher information of φ per unit E/σ² with an
        // unknown complex gain, by finite differences of the steering phases
        for (kind, m) in
            [(ArrayKind::Ula, 2u32), (ArrayKind::Ula, 8), (ArrayKind::Uca, 3), (ArrayKind::Uca, 16)]
        {
            let a = ArrayGeometry::new(kind, m);
            for phi in [0.3, 1.2, 2.0, 4.0] {
                let h = 1e-6;
                let d: Vec<f64> = (0..m as usize)
                    .map(|i| (a.phase(i, phi + h) - a.phase(i, phi - h)) / (2.0 * h))
                    .collect();
                let mean = d.iter().sum::<f64>() / f64::from(m);
                let g: f64 = 2.0 * d.iter().map(|x| (x - mean).powi(2)).sum::<f64>();
                let want = a.angular_information(phi);
                assert!((g / want - 1.0).abs() < 1e-6, "{kind:?} M={m} φ={phi}: {g} vs {want}");
            }
        }
    }

    #[test]
    fn wrapping() {
        assert_eq!(wrap_angle(PI), PI);
        assert!((wrap_angle(-PI) - PI).abs() < 1e-15);
        assert!((wrap_angle(3.0 * PI / 2.0) + PI / 2.0).abs() < 1e-15);
        assert!((wrap_angle(0.1 - 4.0 * TAU) - 0.1).abs() < 1e-12);
    }
}
