//! The constant-velocity Kalman filter of the edge server, loosely coupled: its measurement is
//! an epoch's position fix z (the WLS estimate, m) with covariance R (m², the inverse of the
//! fit's Fisher information), and its state s = (x, y, vₓ, v_y).
//!
//! Predict over Δ: s ← F s, P ← F P Fᵀ + Q, with F = [[I, Δ I], [0, I]] and
//! Q = q·[[Δ³/3 I, Δ²/2 I], [Δ²/2 I, Δ I]] (q the acceleration PSD, m²/s³). Update with
//! H = [I 0]: ν = z − H s, S = H P Hᵀ + R, K = P Hᵀ S⁻¹, s ← s + K ν, and
//! P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ (Joseph's form, which keeps P symmetric and positive). Consistency is judged by the
//! normalised errors: NEES = (s − s_true)ᵀ P⁻¹ (s − s_true) ~ χ²(4) and NIS = νᵀ S⁻¹ ν ~ χ²(2)
//! when the models hold. [`pcrb_step`] is the posterior Cramér-Rao bound's recursion
//! J ← (Q + F J⁻¹ Fᵀ)⁻¹ + Hᵀ R⁻¹ H, the reference line of a track (for these linear Gaussian
//! models the filter's P is its inverse exactly).

use crate::error::{Error, Result};
use crate::geometry::{Point, Sym2};
use crate::tracking::motion::Kinematics;

/// A 4 × 4 matrix, row-major.
pub type Mat4 = [[f64; 4]; 4];

fn mul(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut c = [[0.0; 4]; 4];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &Mat4) -> Mat4 {
    let mut t = [[0.0; 4]; 4];
    for (i, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            t[j][i] = *v;
        }
    }
    t
}

fn add(a: &Mat4, b: &Mat4) -> Mat4 {
    let mut c = *a;
    for (row, brow) in c.iter_mut().zip(b) {
        for (v, w) in row.iter_mut().zip(brow) {
            *v += w;
        }
    }
    c
}

/// The inverse of a 4 × 4 matrix (Gauss-Jordan with partial pivoting); `None` when it is
/// singular.
pub fn inverse(a: &Mat4) -> Option<Mat4> {
    let mut m = *a;
    let mut inv = identity();
    for col in 0..4 {
        let pivot = (col..4).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() < 1e-300 || !m[pivot][col].is_finite() {
            return None;
        }
        m.swap(col, pivot);
        inv.swap(col, pivot);
        let d = m[col][col];
        for j in 0..4 {
            m[col][j] /= d;
            inv[col][j] /= d;
        }
        for i in (0..4).filter(|&i| i != col) {
            let f = m[i][col];
            for j in 0..4 {
                m[i][j] -= f * m[col][j];
                inv[i][j] -= f * inv[col][j];
            }
        }
    }
    Some(inv)
}

fn identity() -> Mat4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

/// F of the constant-velocity model over `dt` seconds.
pub fn transition(dt: f64) -> Mat4 {
    let mut f = identity();
    f[0][2] = dt;
    f[1][3] = dt;
    f
}

/// Q of the white-acceleration model over `dt` seconds with PSD `q` (m²/s³).
pub fn process_noise(dt: f64, q: f64) -> Mat4 {
    let (a, b, c) = (q * dt.powi(3) / 3.0, q * dt * dt / 2.0, q * dt);
    [[a, 0.0, b, 0.0], [0.0, a, 0.0, b], [b, 0.0, c, 0.0], [0.0, b, 0.0, c]]
}

/// The filter's state and covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct CvKalman {
    /// (x, y, vₓ, v_y), m and m/s.
    pub state: [f64; 4],
    /// Its covariance.
    pub covariance: Mat4,
    /// The acceleration PSD q assumed, m²/s³.
    pub accel_psd: f64,
}

/// What an update saw: the innovation and its normalised square.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Innovation {
    /// ν = z − H s, m.
    pub residual: Point,
    /// νᵀ S⁻¹ ν (~ χ²(2) when the models hold).
    pub nis: f64,
}

impl CvKalman {
    /// A filter started at the fix `position` with covariance `position_cov` (m²), the
    /// velocity unknown with variance `velocity_var` (m²/s²) per axis, assuming PSD `accel_psd`.
    pub fn new(position: Point, position_cov: Sym2, velocity_var: f64, accel_psd: f64) -> Result<Self> {
        if !(accel_psd.is_finite() && accel_psd >= 0.0) {
            return Err(Error::invalid(
                "estimator.accel_psd",
                accel_psd,
                "must be a finite PSD >= 0 (m^2/s^3)",
            ));
        }
        if !(velocity_var.is_finite() && velocity_var > 0.0) {
            return Err(Error::invalid("velocity_var", velocity_var, "must be a finite variance > 0"));
        }
        position_cov.spd_inverse().ok_or_else(|| {
            Error::invalid("position_cov", format!("{position_cov:?}"), "must be positive definite")
        })?;
        let c = position_cov;
        let v = velocity_var;
        let p = [[c.xx, c.xy, 0.0, 0.0], [c.xy, c.yy, 0.0, 0.0], [0.0, 0.0, v, 0.0], [0.0, 0.0, 0.0, v]];
        Ok(CvKalman { state: [position.x, position.y, 0.0, 0.0], covariance: p, accel_psd })
    }

    /// The predicted position, m.
    pub fn position(&self) -> Point {
        Point::new(self.state[0], self.state[1])
    }

    /// The position block of the covariance, m².
    pub fn position_cov(&self) -> Sym2 {
        let p = &self.covariance;
        Sym2 { xx: p[0][0], xy: p[0][1], yy: p[1][1] }
    }

    /// Predicts `dt` seconds ahead.
    pub fn predict(&mut self, dt: f64) {
        let f = transition(dt);
        let s = self.state;
        self.state = [s[0] + dt * s[2], s[1] + dt * s[3], s[2], s[3]];
        self.covariance =
            add(&mul(&mul(&f, &self.covariance), &transpose(&f)), &process_noise(dt, self.accel_psd));
    }

    /// Updates with the fix `z` of covariance `r` (positive definite, else an error naming it).
    pub fn update(&mut self, z: Point, r: Sym2) -> Result<Innovation> {
        let p = self.covariance;
        let nu = Point::new(z.x - self.state[0], z.y - self.state[1]);
        let s = Sym2 { xx: p[0][0] + r.xx, xy: p[0][1] + r.xy, yy: p[1][1] + r.yy };
        let s_inv = s
            .spd_inverse()
            .ok_or_else(|| Error::invalid("fix covariance", format!("{r:?}"), "must be positive definite"))?;
        // K = P Hᵀ S⁻¹: 4 × 2
        let k: [[f64; 2]; 4] = std::array::from_fn(|i| {
            [p[i][0] * s_inv.xx + p[i][1] * s_inv.xy, p[i][0] * s_inv.xy + p[i][1] * s_inv.yy]
        });
        for (i, row) in k.iter().enumerate() {
            self.state[i] += row[0] * nu.x + row[1] * nu.y;
        }
        // Joseph's form: (I − K H) P (I − K H)ᵀ + K R Kᵀ
        let mut a = identity();
        for (i, row) in k.iter().enumerate() {
            a[i][0] -= row[0];
            a[i][1] -= row[1];
        }
        let mut krk = [[0.0; 4]; 4];
        for (i, ki) in k.iter().enumerate() {
            for (j, kj) in k.iter().enumerate() {
                krk[i][j] = ki[0] * (r.xx * kj[0] + r.xy * kj[1]) + ki[1] * (r.xy * kj[0] + r.yy * kj[1]);
            }
        }
        self.covariance = add(&mul(&mul(&a, &p), &transpose(&a)), &krk);
        // νᵀ S⁻¹ ν: the adjugate form of S over its determinant
        let nis = s.adjugate_form(nu.x, nu.y) / s.det();
        Ok(Innovation { residual: nu, nis })
    }

    /// The normalised innovation squared νᵀ S⁻¹ ν that [`CvKalman::update`] would see for the
    /// fix `z` of covariance `r`, without updating (`None` when S is singular).
    pub fn fix_nis(&self, z: Point, r: &Sym2) -> Option<f64> {
        let p = &self.covariance;
        let nu = Point::new(z.x - self.state[0], z.y - self.state[1]);
        let s = Sym2 { xx: p[0][0] + r.xx, xy: p[0][1] + r.xy, yy: p[1][1] + r.yy };
        let det = s.det();
        (det.is_finite() && det > 0.0).then(|| s.adjugate_form(nu.x, nu.y) / det)
    }

    /// The extended Kalman update with one scalar measurement whose innovation is `residual`
    /// (measured − predicted), of variance `variance`, and whose gradient with respect to the
    /// position is `h` (the velocity does not enter it): a range (h the unit vector from the
    /// anchor) or a bearing (h = (−sin θ, cos θ)/d). Joseph's form. Returns the normalised
    /// innovation squared ν²/S (~ χ²(1) when the models hold).
    pub fn update_scalar(&mut self, h: Point, residual: f64, variance: f64) -> Result<f64> {
        self.update_linearised([h.x, h.y, 0.0, 0.0], residual, variance)
    }

    /// The extended Kalman update with one scalar measurement of gradient `h` with respect to
    /// the whole state (x, y, vₓ, v_y): a range rate, h = ((v − ṙ u)/d, u). Joseph's form;
    /// returns ν²/S.
    pub fn update_linearised(&mut self, h: [f64; 4], residual: f64, variance: f64) -> Result<f64> {
        if !(variance.is_finite()
            && variance > 0.0
            && residual.is_finite()
            && h.iter().all(|x| x.is_finite()))
        {
            return Err(Error::invalid(
                "measurement",
                format!("residual {residual}, variance {variance}"),
                "must be finite with a variance > 0",
            ));
        }
        let p = self.covariance;
        // P Hᵀ (4) and S = H P Hᵀ + R
        let ph: [f64; 4] = std::array::from_fn(|i| (0..4).map(|j| p[i][j] * h[j]).sum());
        let s = (0..4).map(|i| h[i] * ph[i]).sum::<f64>() + variance;
        let k: [f64; 4] = std::array::from_fn(|i| ph[i] / s);
        for (x, ki) in self.state.iter_mut().zip(&k) {
            *x += ki * residual;
        }
        let mut a = identity();
        for (i, ki) in k.iter().enumerate() {
            for (j, hj) in h.iter().enumerate() {
                a[i][j] -= ki * hj;
            }
        }
        let mut krk = [[0.0; 4]; 4];
        for (i, row) in krk.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = k[i] * variance * k[j];
            }
        }
        self.covariance = add(&mul(&mul(&a, &p), &transpose(&a)), &krk);
        Ok(residual * residual / s)
    }

    /// The information about the position (1/m²): the inverse of the covariance's position
    /// block (`None` when it is singular).
    pub fn position_information(&self) -> Option<Sym2> {
        self.position_cov().spd_inverse()
    }

    /// The normalised estimation error squared against the truth (~ χ²(4) when consistent);
    /// `None` when the covariance is singular or the NEES overflows.
    pub fn nees(&self, truth: &Kinematics) -> Option<f64> {
        let inv = inverse(&self.covariance)?;
        let e = [
            self.state[0] - truth.position.x,
            self.state[1] - truth.position.y,
            self.state[2] - truth.velocity.0,
            self.state[3] - truth.velocity.1,
        ];
        let nees: f64 = (0..4).map(|i| (0..4).map(|j| e[i] * inv[i][j] * e[j]).sum::<f64>()).sum();
        // (a NEES that overflows is no statistic: undefined, like one of a singular covariance)
        nees.is_finite().then_some(nees)
    }
}

/// One step of the posterior Cramér-Rao bound's information: J ← (Q + F J⁻¹ Fᵀ)⁻¹ + Hᵀ R⁻¹ H
/// over `dt` with PSD `q`, for a fix of covariance `r` (`None` when a matrix is singular).
pub fn pcrb_step(j: &Mat4, dt: f64, q: f64, r: &Sym2) -> Option<Mat4> {
    pcrb_step_information(j, dt, q, &r.spd_inverse()?)
}

/// [`pcrb_step`] with the measurement's position information `info` (1/m²) given directly,
/// which may be singular (one range: its information has rank one).
pub fn pcrb_step_information(j: &Mat4, dt: f64, q: f64, info: &Sym2) -> Option<Mat4> {
    let f = transition(dt);
    let predicted = add(&process_noise(dt, q), &mul(&mul(&f, &inverse(j)?), &transpose(&f)));
    let mut next = inverse(&predicted)?;
    next[0][0] += info.xx;
    next[0][1] += info.xy;
    next[1][0] += info.xy;
    next[1][1] += info.yy;
    Some(next)
}

/// The information matrix of a state whose position has information `position` (1/m²) and
/// whose velocity components have variance `velocity_var` each (m²/s²), independent.
pub fn information_start(position: &Sym2, velocity_var: f64) -> Mat4 {
    let v = 1.0 / velocity_var;
    let p = position;
    [[p.xx, p.xy, 0.0, 0.0], [p.xy, p.yy, 0.0, 0.0], [0.0, 0.0, v, 0.0], [0.0, 0.0, 0.0, v]]
}

/// √tr of the position block of J⁻¹, m: the bound on the RMS position error (`None` when J
/// is singular).
pub fn position_bound(j: &Mat4) -> Option<f64> {
    let c = inverse(j)?;
    let t = c[0][0] + c[1][1];
    (t.is_finite() && t >= 0.0).then(|| t.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracking::motion::{Motion, Trajectory};
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    /// Filter consistency on constant-velocity tracks with Gaussian fixes of σ = 0.3 m
    /// (correlated: ρ = 0.4), an epoch every 10 ms: the NEES averaged over 200 tracks at each of
    /// 150 epochs stays within the two-sided 99 % χ²(4·200)/200 bounds at ≥ 97 % of the epochs,
    /// and the mean NEES and NIS over everything are 4 and 2 within 4 standard errors (of the
    /// 200 independent track means).
    #[test]
    fn nees_and_nis_are_within_their_chi_square_bounds() {
        let (tracks, epochs, dt, q) = (200usize, 150usize, 0.01, 0.5);
        let (sx, sy, rho) = (0.3f64, 0.3f64, 0.4f64);
        let r = Sym2 { xx: sx * sx, xy: rho * sx * sy, yy: sy * sy };
        // the Cholesky factor of R, to draw the fixes
        let (l11, l21) = (sx, rho * sy);
        let l22 = sy * (1.0 - rho * rho).sqrt();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(8);
        let mut anees = vec![0.0; epochs];
        let (mut track_nees, mut track_nis) = (Vec::new(), Vec::new());
        for _ in 0..tracks {
            let motion = Motion::ConstantVelocity { speed_mps: 1.0, accel_psd: q };
            let mut truth = Trajectory::new(motion, Point::new(5000.0, 5000.0), 1e4, 1e4, &mut rng).unwrap();
            let fix = |t: &Trajectory, rng: &mut rand_xoshiro::Xoshiro256PlusPlus| {
                let (z1, z2): (f64, f64) = (StandardNormal.sample(rng), StandardNormal.sample(rng));
                let p = t.state.position;
                Point::new(p.x + l11 * z1, p.y + l21 * z1 + l22 * z2)
            };
            // started from the first fix, the velocity's prior covering the truth (1 m/s)
            let z0 = fix(&truth, &mut rng);
            let mut kf = CvKalman::new(z0, r, 1.0, q).unwrap();
            // the truth's velocity is drawn with speed 1 m/s in a uniform direction: its per-axis
            // variance is 1/2, which the prior's 1 over-covers; the first epochs are skipped
            let (mut nees_sum, mut nis_sum) = (0.0, 0.0);
            for (e, average) in anees.iter_mut().enumerate() {
                truth.advance(dt, &mut rng);
                kf.predict(dt);
                let innovation = kf.update(fix(&truth, &mut rng), r).unwrap();
                let nees = kf.nees(&truth.state).unwrap();
                *average += nees / tracks as f64;
                if e >= 50 {
                    nees_sum += nees;
                    nis_sum += innovation.nis;
                }
            }
            track_nees.push(nees_sum / (epochs - 50) as f64);
            track_nis.push(nis_sum / (epochs - 50) as f64);
        }
        // 99 % bounds of χ²(800)/200 by the Wilson-Hilferty approximation
        let n = 4.0 * tracks as f64;
        let bound =
            |z: f64| n * (1.0 - 2.0 / (9.0 * n) + z * (2.0 / (9.0 * n)).sqrt()).powi(3) / tracks as f64;
        let (lo, hi) = (bound(-2.5758), bound(2.5758));
        let inside =
            anees[50..].iter().filter(|&&a| (lo..=hi).contains(&a)).count() as f64 / (epochs - 50) as f64;
        assert!(inside >= 0.97, "ANEES inside [{lo:.3}, {hi:.3}] at {inside} of the epochs");
        for (xs, expected, what) in [(&track_nees, 4.0, "NEES"), (&track_nis, 2.0, "NIS")] {
            let m = xs.iter().sum::<f64>() / xs.len() as f64;
            let sd = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1) as f64).sqrt();
            let se = sd / (xs.len() as f64).sqrt();
            assert!((m - expected).abs() < 4.0 * se, "mean {m} against {expected} (SE {se})");
            println!("mean {what} {m:.4} (expected {expected}, SE {se:.4})");
        }
        println!("ANEES inside the 99 % bounds [{lo:.3}, {hi:.3}] at {:.1} % of the epochs", 100.0 * inside);
    }

    /// For linear Gaussian models the filter's covariance is the inverse of the posterior
    /// Cramér-Rao bound's information, step by step.
    #[test]
    fn the_filter_covariance_is_the_posterior_crb() {
        let r = Sym2 { xx: 0.04, xy: 0.01, yy: 0.09 };
        let mut kf = CvKalman::new(Point::new(0.0, 0.0), r, 4.0, 0.3).unwrap();
        let mut j = inverse(&kf.covariance).unwrap();
        for step in 0..200 {
            let dt = 0.01 + 0.001 * (step % 7) as f64;
            kf.predict(dt);
            kf.update(Point::new(0.1, -0.2), r).unwrap();
            j = pcrb_step(&j, dt, 0.3, &r).unwrap();
            let crb = inverse(&j).unwrap();
            for (a, b) in kf.covariance.iter().flatten().zip(crb.iter().flatten()) {
                assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "step {step}: {a} against {b}");
            }
        }
        // and the matrix helpers invert
        let m = add(&mul(&transition(0.5), &transpose(&transition(0.5))), &identity());
        let prod = mul(&m, &inverse(&m).unwrap());
        for (i, row) in prod.iter().enumerate() {
            for (k, v) in row.iter().enumerate() {
                assert!((v - if i == k { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        assert!(inverse(&[[0.0; 4]; 4]).is_none());
        assert!(CvKalman::new(Point::new(0.0, 0.0), Sym2 { xx: 1.0, xy: 2.0, yy: 1.0 }, 1.0, 0.1).is_err());
    }
}
