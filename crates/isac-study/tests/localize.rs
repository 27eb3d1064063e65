//! `localize` with the reporters' own variances (docs/localize.md): the reported covariance is
//! what the errors of many draws have. Ranges with Gaussian errors of a known σ (2 cm, a user's
//! channel model far from the paper's eCRLB) from four APs around a target: the fraction of
//! estimates inside the reported 1-σ and 2-σ ellipses (Mahalanobis distance ≤ 1, ≤ 2) against
//! the χ²₂ law's 39.35 % and 86.47 %, within 4 binomial standard errors; and the goodness-of-fit
//! test holds its false-alarm level.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail by panicking

use isac::geometry::Point;
use isac_study::localize::{Input, ReportIn, localize_input};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_xoshiro::Xoshiro256PlusPlus;

#[test]
fn the_reported_ellipse_covers_what_the_users_variances_say() {
    let aps =
        vec![Point::new(0.0, 0.0), Point::new(120.0, 10.0), Point::new(60.0, 110.0), Point::new(-20.0, 90.0)];
    let target = Point::new(47.0, 41.0);
    let sigma = 0.02;
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    let n = 2000;
    let (mut inside1, mut inside2, mut rejected) = (0, 0, 0);
    for _ in 0..n {
        let reports = aps
            .iter()
            .enumerate()
            .map(|(ap, a)| ReportIn {
                ap,
                range_m: Some(a.distance(target) + noise.sample(&mut rng)),
                rss_dbm: None,
                samples: 168,
                variance_m2: Some(sigma * sigma),
            })
            .collect();
        let input = Input {
            aps: aps.clone(),
            reports,
            k: Some(3),
            previous_estimate: None,
            scenario: toml::Table::new(),
            region: None,
            fit_false_alarm: Some(0.05),
            hall: None,
        };
        let l = localize_input(&input, None).unwrap();
        let c = l.covariance.expect("a covariance");
        // the reported 1-σ ellipse is of the user's 2 cm, not of the paper's eCRLB
        assert!(l.residuals.iter().all(|r| (r.sigma_m - sigma).abs() < 1e-15));
        let (dx, dy) = (l.estimate.x - target.x, l.estimate.y - target.y);
        let det = c[0][0] * c[1][1] - c[0][1] * c[1][0];
        let m2 = (c[1][1] * dx * dx - 2.0 * c[0][1] * dx * dy + c[0][0] * dy * dy) / det;
        inside1 += usize::from(m2 <= 1.0);
        inside2 += usize::from(m2 <= 4.0);
        rejected += usize::from(!l.fit.consistent);
    }
    let share = |k: usize| k as f64 / n as f64;
    let se = |p: f64| (p * (1.0 - p) / n as f64).sqrt();
    let (p1, p2) = (1.0 - (-0.5f64).exp(), 1.0 - (-2.0f64).exp());
    println!(
        "inside the 1-σ ellipse {:.4} (χ²₂: {p1:.4}), the 2-σ one {:.4} ({p2:.4}); fit rejected {:.4} (level 0.05)",
        share(inside1),
        share(inside2),
        share(rejected)
    );
    assert!((share(inside1) - p1).abs() < 4.0 * se(p1), "1-σ: {}", share(inside1));
    assert!((share(inside2) - p2).abs() < 4.0 * se(p2), "2-σ: {}", share(inside2));
    // χ² of 4 − 2 = 2 degrees of freedom: rejected at its false-alarm level
    assert!((share(rejected) - 0.05).abs() < 4.0 * se(0.05), "rejected: {}", share(rejected));
}

#[test]
fn without_the_users_variances_the_papers_model_is_used_and_bad_ones_are_refused() {
    let aps = vec![Point::new(0.0, 0.0), Point::new(100.0, 0.0), Point::new(0.0, 100.0)];
    let target = Point::new(30.0, 40.0);
    let input = |variance: Option<f64>| Input {
        aps: aps.clone(),
        reports: aps
            .iter()
            .enumerate()
            .map(|(ap, a)| ReportIn {
                ap,
                range_m: Some(a.distance(target)),
                rss_dbm: None,
                samples: 168,
                variance_m2: variance,
            })
            .collect(),
        k: None,
        previous_estimate: None,
        scenario: toml::Table::new(),
        region: None,
        fit_false_alarm: None,
        hall: None,
    };
    let paper = localize_input(&input(None), None).unwrap();
    let link = isac::params::RadioParams::default().link_budget();
    let r0 = &paper.residuals[0];
    assert_eq!(r0.sigma_m, isac::bounds::crlb_range_complex(&link, r0.range_m, 168).sqrt());
    // a 10 cm σ: the ellipse scales with it, the estimate does not move (equal weights)
    let own = localize_input(&input(Some(0.01)), None).unwrap();
    assert!(own.residuals.iter().all(|r| (r.sigma_m - 0.1).abs() < 1e-15));
    assert!((own.estimate.x - 30.0).abs() < 1e-6 && (own.estimate.y - 40.0).abs() < 1e-6);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let err = localize_input(&input(Some(bad)), None).unwrap_err();
        assert!(format!("{err:#}").contains("reports[0].variance_m2"), "{err:#}");
    }
}
