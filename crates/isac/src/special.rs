//! Special functions: ln Γ, the regularised incomplete gamma function, and the χ² law's
//! survival function and quantile (the residual test's level, the trackers' gates, the
//! goodness of fit of `isac localize`).

use std::f64::consts::PI;

/// ln Γ(x) for x > 0 (Lanczos, g = 7, 9 terms: relative error below 1e-14).
pub fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // reflection: Γ(x) Γ(1 − x) = π / sin(πx)
        return (PI / (PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = G.iter().enumerate().skip(1).fold(G[0], |acc, (i, g)| acc + g / (x + i as f64));
    0.5 * (2.0 * PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

/// Q(a, x) = Γ(a, x)/Γ(a), the upper regularised incomplete gamma function (a > 0, x ≥ 0): its
/// series below x = a + 1, its continued fraction (modified Lentz) above.
pub fn gamma_q(a: f64, x: f64) -> f64 {
    if x.is_nan() || x <= 0.0 {
        return 1.0;
    }
    let log_prefactor = -x + a * x.ln() - ln_gamma(a);
    if x < a + 1.0 {
        let (mut term, mut sum, mut n) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            n += 1.0;
            term *= x / n;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * log_prefactor.exp()).clamp(0.0, 1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let delta = d * c;
            h *= delta;
            if (delta - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (log_prefactor.exp() * h).clamp(0.0, 1.0)
    }
}

/// P(χ²_dof ≥ x), the survival function of the chi-square law with `dof` ≥ 1 degrees of freedom.
pub fn chi2_survival(x: f64, dof: usize) -> f64 {
    gamma_q(dof.max(1) as f64 / 2.0, x / 2.0)
}

/// The χ² quantile with `dof` degrees of freedom whose survival probability is `p` (by
/// bisection on [`chi2_survival`]); +∞ for p = 0.
pub fn chi2_quantile(p: f64, dof: usize) -> f64 {
    if p <= 0.0 {
        return f64::INFINITY;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while chi2_survival(hi, dof) > p {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_survival(mid, dof) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chi_square_tail_has_its_tabulated_values() {
        // the 5 % and 0.1 % points of χ²_1, χ²_2, χ²_5, χ²_30
        for (x, dof, p) in [
            (3.841_458_820_694_124, 1, 0.05),
            (10.827_566_170_662_733, 1, 0.001),
            (5.991_464_547_107_979, 2, 0.05),
            (11.070_497_693_516_351, 5, 0.05),
            (43.772_971_825_742_19, 30, 0.05),
        ] {
            let got = chi2_survival(x, dof);
            assert!((got / p - 1.0).abs() < 1e-9, "χ²_{dof} at {x}: {got} vs {p}");
        }
        // even dof: Q(m, y) = e^{−y} Σ_{k<m} y^k/k! exactly (dof = 30: m = 15)
        for x in [5.0, 20.0, 29.0, 31.0, 59.703_066_461_166_5, 120.0] {
            let y: f64 = x / 2.0;
            let (mut term, mut sum) = (1.0, 1.0);
            for k in 1..15 {
                term *= y / k as f64;
                sum += term;
            }
            let exact = (-y).exp() * sum;
            assert!(
                (chi2_survival(x, 30) / exact - 1.0).abs() < 1e-10,
                "{x}: {} vs {exact}",
                chi2_survival(x, 30)
            );
        }
        // χ²_2 is exponential: exp(−x/2), on both sides of the series/fraction switch
        for x in [0.1, 1.0, 2.9, 3.1, 20.0, 200.0] {
            assert!((chi2_survival(x, 2) / (-x / 2.0f64).exp() - 1.0).abs() < 1e-12, "{x}");
        }
        assert_eq!(chi2_survival(0.0, 3), 1.0);
        assert!(chi2_survival(1e6, 3) == 0.0);
        // Γ(5) = 24, Γ(1/2) = √π
        assert!((ln_gamma(5.0) - 24f64.ln()).abs() < 1e-13);
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }

    #[test]
    fn gamma_function() {
        // Γ(n) = (n − 1)!, Γ(1/2) = √π, Γ(3/4) = 1.2254167024651776
        for (n, fact) in [(1.0, 1.0), (2.0, 1.0), (5.0, 24.0), (11.0, 3_628_800.0)] {
            assert!((ln_gamma(n) - f64::ln(fact)).abs() < 1e-12, "{n}");
        }
        assert!((ln_gamma(0.5).exp() - PI.sqrt()).abs() < 1e-13);
        assert!((ln_gamma(0.75).exp() - 1.225_416_702_465_177_6).abs() < 1e-13);
        assert!((ln_gamma(0.25).exp() - 3.625_609_908_221_908).abs() < 1e-12);
    }
}
