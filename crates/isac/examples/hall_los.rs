//! Lines of sight in drawn halls against TR 38.901's P_LOS (docs/hall.md):
//!
//! 1. per sub-scenario (InF-SL, DL, SH, DH in their calibration halls) and distance bin, the LOS
//!    fraction of the links of drawn halls (boxes of side d_c, and of the side 4·d_c/π whose
//!    long-range decay is the TR's) against the mean of Table 7.4.2-1's P_LOS(d_2D) over the
//!    same links, with the binomial standard error of each fraction;
//! 2. the number of APs in LOS of a target, drawn halls against independent coins with the
//!    TR's P_LOS at the same distances: its mean, standard deviation and P(no AP in LOS), for
//!    N = 40 to 400 APs.
//!
//! `cargo run --release -p isac --example hall_los [-- --halls H] [--part 1|2]`

// a measurement program on scenarios it builds itself: a failed one is a bug, shown by the panic
#![allow(clippy::expect_used)]

use isac::montecarlo::trial_deployment;
use isac::params::{FadingKind, HallLayout, InfSubscenario};
use isac::scenario::Scenario;

/// (label, sub-scenario, hall length, hall width) of the factory study (Table 7.8-7).
const HALLS: [(&str, InfSubscenario, f64, f64); 4] = [
    ("InF-SL", InfSubscenario::Sl, 120.0, 60.0),
    ("InF-DL", InfSubscenario::Dl, 300.0, 150.0),
    ("InF-SH", InfSubscenario::Sh, 300.0, 150.0),
    ("InF-DH", InfSubscenario::Dh, 120.0, 60.0),
];

/// Upper edges of the distance bins, m.
const BINS: [f64; 7] = [2.0, 5.0, 10.0, 20.0, 40.0, 80.0, f64::INFINITY];

fn scenario(sub: InfSubscenario, l: f64, w: f64, n: usize, size_scale: Option<f64>) -> Scenario {
    let mut s = Scenario::default();
    s.channel.fading = FadingKind::Inf;
    s.channel.inf_subscenario = sub;
    s.deployment.area_width_m = l;
    s.deployment.area_height_m = w;
    s.deployment.n_aps = n;
    s.selection.k = 3;
    if let Some(f) = size_scale {
        s.channel.hall_layout = HallLayout::Drawn;
        s.channel.machine_size_m = Some(f * sub.clutter().1);
    }
    s.validate().expect("a valid scenario");
    s
}

fn arg(name: &str) -> Option<String> {
    let args: Vec<String> = std::env::args().collect();
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1).cloned())
}

fn bin_label(i: usize) -> String {
    let lo = if i == 0 { 0.0 } else { BINS[i - 1] };
    if BINS[i].is_finite() { format!("{lo}-{}", BINS[i]) } else { format!("≥ {lo}") }
}

fn part1(halls: u64) {
    println!("## 1. LOS fraction of drawn halls against TR 38.901 Table 7.4.2-1, by distance bin\n");
    println!("{halls} halls per sub-scenario, 100 APs and a target on free floor in each; the TR column is");
    println!("the mean P_LOS(d_2D) over the same links; ± is the binomial standard error.\n");
    for (label, sub, l, w) in HALLS {
        println!("### {label} ({l} × {w} m)\n");
        print!("| d_2D (m) | links |");
        for f in ["d_c", "4·d_c/π"] {
            print!(" drawn, side {f} | TR |");
        }
        println!();
        println!("|---|---|---|---|---|---|");
        let mut rows: Vec<Vec<(u64, f64, f64)>> = vec![vec![(0, 0.0, 0.0); 2]; BINS.len()];
        for (k, f) in [1.0, 4.0 / std::f64::consts::PI].into_iter().enumerate() {
            let s = scenario(sub, l, w, 100, Some(f));
            let hall = s.hall().expect("a factory hall");
            for trial in 0..halls {
                let d = trial_deployment(&s, 1, 0, trial).expect("a deployment");
                for n in 0..d.aps.len() {
                    let r = d.range(n);
                    let b = BINS.iter().position(|e| r < *e).unwrap_or(BINS.len() - 1);
                    let cell = &mut rows[b][k];
                    cell.0 += 1;
                    cell.1 += f64::from(u8::from(d.links[n].los));
                    cell.2 += hall.p_los(r);
                }
            }
        }
        for (b, row) in rows.iter().enumerate() {
            print!("| {} | {} |", bin_label(b), row[0].0);
            for &(count, los, tr) in row {
                if count == 0 {
                    print!(" – | – |");
                    continue;
                }
                let (p, q) = (los / count as f64, tr / count as f64);
                let se = (p * (1.0 - p) / count as f64).sqrt();
                print!(" {p:.3} ± {se:.3} | {q:.3} |");
            }
            println!();
        }
        println!();
    }
}

fn part2(halls: u64) {
    println!("## 2. APs in LOS of a target: drawn halls (side d_c) against independent coins\n");
    println!(
        "{halls} halls per point; the coins are the TR's P_LOS(d_2D) at each AP's distance, independent.\n"
    );
    println!("| hall | N | drawn: mean | sd | P(0) | coins: mean | sd | P(0) |");
    println!("|---|---|---|---|---|---|---|---|");
    for (label, sub, l, w) in HALLS {
        for n in [40usize, 100, 200, 400] {
            let s = scenario(sub, l, w, n, Some(1.0));
            let hall = s.hall().expect("a factory hall");
            let (mut drawn, mut coin_mean, mut coin_var, mut coin_p0) = (Vec::new(), 0.0, 0.0, 0.0);
            for trial in 0..halls {
                let d = trial_deployment(&s, 2, 0, trial).expect("a deployment");
                drawn.push(d.links.iter().filter(|l| l.los).count() as f64);
                let p: Vec<f64> = (0..d.aps.len()).map(|i| hall.p_los(d.range(i))).collect();
                let mean: f64 = p.iter().sum();
                coin_mean += mean;
                // the law of total variance over the geometries
                coin_var += p.iter().map(|p| p * (1.0 - p)).sum::<f64>() + mean * mean;
                coin_p0 += p.iter().map(|p| 1.0 - p).product::<f64>();
            }
            let h = halls as f64;
            let mean = drawn.iter().sum::<f64>() / h;
            let sd = (drawn.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (h - 1.0)).sqrt();
            let p0 = drawn.iter().filter(|x| **x == 0.0).count() as f64 / h;
            let cm = coin_mean / h;
            let csd = (coin_var / h - cm * cm).max(0.0).sqrt();
            println!(
                "| {label} | {n} | {mean:.2} | {sd:.2} | {p0:.3} | {cm:.2} | {csd:.2} | {:.3} |",
                coin_p0 / h
            );
        }
    }
}

fn main() {
    let halls: u64 = arg("--halls").map_or(200, |v| v.parse().expect("--halls: a count"));
    match arg("--part").as_deref() {
        Some("1") => part1(halls),
        Some("2") => part2(halls),
        _ => {
            part1(halls);
            part2(halls);
        }
    }
}
