//! Frame structure and the communication side of the trade-off (eqs. 1, 6-8).

use crate::geometry::Point;
use crate::params::{FrameParams, RadioParams};
use crate::units::noise_power_watts;
use std::f64::consts::PI;

pub use crate::params::frame::max_iterations;

/// Sensing RBs per iteration, ρ = K · (RBs per sensing AP).
pub fn rbs_per_iteration(k: usize, rbs_per_ap: u32) -> u64 {
    k as u64 * rbs_per_ap as u64
}

/// Throughput loss over one frame when `iterations` sensing iterations of `rho` RBs each are
/// taken from the `F · N_RB` RBs of the frame: `iterations · ρ / (F · N_RB)`.
///
/// With `iterations = J_max` this is the loss when the whole sensing budget is reserved
/// (docs/model.md; K = 3: 2.83 % at T_L = 0, 0.283 % at T_L = 5). With the iterations actually
/// used it is the loss when the RBs of unused iterations are released after convergence.
/// Per iteration, `ρ / (F_S · N_RB)` is eq. (8)'s loss within the iteration's slots.
pub fn throughput_loss(frame: &FrameParams, rho: u64, iterations: u32) -> f64 {
    (iterations as f64 * rho as f64) / (frame.slots_per_frame as f64 * frame.n_rb as f64)
}

/// Eq. (8): effective sum-rate after the sensing loss.
pub fn effective_sum_rate(r0: f64, loss: f64) -> f64 {
    r0 * (1.0 - loss)
}

/// Free-space power gain `|h|² = (λ / (4π d))²` of a LoS link (Section IV).
pub fn free_space_gain(wavelength_m: f64, d_m: f64) -> f64 {
    (wavelength_m / (4.0 * PI * d_m)).powi(2)
}

/// Eqs. (6)-(7): downlink sum-rate R_0, bit/s.
///
/// `users[n]` are the U users of AP n. Each AP serves its users on orthogonal shares
/// B = B_T / U of the band; user i of AP n is interfered by every other AP j ≠ n, which serves
/// its own i-th user on the same share, at power `p_j |h_{j,u}|²` (docs/model.md).
pub fn downlink_sum_rate(aps: &[Point], users: &[Vec<Point>], radio: &RadioParams) -> f64 {
    let u_max = users.iter().map(Vec::len).max().unwrap_or(0);
    if u_max == 0 {
        return 0.0;
    }
    let b = radio.bandwidth_hz / u_max as f64;
    let noise = noise_power_watts(radio.noise_psd_dbm_per_hz, b, radio.noise_figure_db);
    let (signal, interference) = received_powers(aps, users, radio.tx_power_w(), radio.wavelength_m);
    let mut rate = 0.0;
    for (s, i) in signal.iter().zip(&interference) {
        rate += b * (s / (noise + i)).ln_1p() / std::f64::consts::LN_2;
    }
    rate
}

/// Every user's received signal power and interference (the other APs' powers, summed in
/// AP order), in the order of `users` flattened. The loop runs over APs and, inside, over
/// all users at once, so that it vectorises ([`crate::simd`]) while each user's sum keeps
/// the AP order of the plain double loop (the same bits).
fn received_powers(aps: &[Point], users: &[Vec<Point>], p: f64, wavelength_m: f64) -> (Vec<f64>, Vec<f64>) {
    let (mut ux, mut uy, mut owner) = (Vec::new(), Vec::new(), Vec::new());
    for (n, own) in users.iter().enumerate() {
        for u in own {
            ux.push(u.x);
            uy.push(u.y);
            owner.push(n);
        }
    }
    let mut signal = vec![0.0; ux.len()];
    let mut interference = vec![0.0; ux.len()];
    crate::simd::dispatch(
        #[inline(always)]
        || {
            for (j, ap) in aps.iter().enumerate() {
                let rows = signal.iter_mut().zip(interference.iter_mut()).zip(ux.iter().zip(&uy)).zip(&owner);
                for (((s, i), (&x, &y)), &n) in rows {
                    let (dx, dy) = (ap.x - x, ap.y - y);
                    let rx = p * free_space_gain(wavelength_m, (dx * dx + dy * dy).sqrt().max(1e-3));
                    let own = n == j;
                    *s = if own { rx } else { *s };
                    *i = if own { *i } else { *i + rx };
                }
            }
        },
    );
    (signal, interference)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jmax_table_of_fig5() {
        let j: Vec<u32> = (0..=5).map(|tl| max_iterations(10.0, 1.0, tl as f64)).collect();
        assert_eq!(j, vec![10, 5, 3, 2, 2, 1]);
        assert_eq!(max_iterations(0.3, 0.1, 0.0), 3);
        assert_eq!(max_iterations(0.5, 1.0, 0.0), 0);
    }

    #[test]
    fn throughput_loss_of_fig5a() {
        let f = FrameParams::default();
        let k3 = rbs_per_iteration(3, 1);
        let k4 = rbs_per_iteration(4, 1);
        assert!((throughput_loss(&f, k3, 10) - 0.028_301_886_792_452_83).abs() < 1e-15);
        assert!((throughput_loss(&f, k3, 1) - 0.002_830_188_679_245_283).abs() < 1e-15);
        assert!((throughput_loss(&f, k4, 10) - 0.037_735_849_056_603_77).abs() < 1e-15);
        assert!((throughput_loss(&f, k4, 1) - 0.003_773_584_905_660_377).abs() < 1e-15);
    }

    /// Eqs. (6)-(7) as the plain double loop over users and APs.
    fn reference_sum_rate(aps: &[Point], users: &[Vec<Point>], radio: &RadioParams) -> f64 {
        let u_max = users.iter().map(Vec::len).max().unwrap_or(0);
        let b = radio.bandwidth_hz / u_max as f64;
        let noise = noise_power_watts(radio.noise_psd_dbm_per_hz, b, radio.noise_figure_db);
        let p = radio.tx_power_w();
        let mut rate = 0.0;
        for (n, own_users) in users.iter().enumerate() {
            for &u in own_users {
                let (mut signal, mut interference) = (0.0, 0.0);
                for (j, &ap) in aps.iter().enumerate() {
                    let rx = p * free_space_gain(radio.wavelength_m, ap.distance(u).max(1e-3));
                    if j == n {
                        signal = rx;
                    } else {
                        interference += rx;
                    }
                }
                rate += b * (signal / (noise + interference)).ln_1p() / std::f64::consts::LN_2;
            }
        }
        rate
    }

    #[test]
    fn vectorised_sum_rate_is_the_double_loop_bit_for_bit() {
        use crate::deployment::{Deployment, drop_users};
        use crate::params::DeploymentParams;
        use rand::SeedableRng;
        let radio = RadioParams::default();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(3);
        for (n_aps, users_per_ap) in [(1, 1), (2, 3), (40, 5), (7, 1), (13, 9)] {
            for _ in 0..20 {
                let p = DeploymentParams { n_aps, users_per_ap, ..DeploymentParams::default() };
                let d = Deployment::random(&p, &mut rng);
                let mut users = drop_users(&d.aps, &p, &mut rng);
                users[0][0] = d.aps[0]; // a user on its AP: the 1 mm floor
                let (got, want) =
                    (downlink_sum_rate(&d.aps, &users, &radio), reference_sum_rate(&d.aps, &users, &radio));
                assert_eq!(got.to_bits(), want.to_bits(), "N = {n_aps}, U = {users_per_ap}");
            }
        }
    }

    #[test]
    fn single_link_rate_is_shannon() {
        let radio = RadioParams::default();
        let aps = [Point::new(0.0, 0.0)];
        let users = vec![vec![Point::new(3.0, 4.0)]];
        let b = radio.bandwidth_hz;
        let noise = noise_power_watts(-174.0, b, 0.0);
        let snr = radio.tx_power_w() * free_space_gain(0.03, 5.0) / noise;
        let expected = b * (1.0 + snr).log2();
        assert!((downlink_sum_rate(&aps, &users, &radio) / expected - 1.0).abs() < 1e-12);
    }

    #[test]
    fn interference_lowers_the_rate() {
        let radio = RadioParams::default();
        let users = vec![vec![Point::new(3.0, 0.0)], vec![Point::new(50.0, 3.0)]];
        let alone = downlink_sum_rate(&[Point::new(0.0, 0.0)], &users[..1], &radio);
        let both = downlink_sum_rate(&[Point::new(0.0, 0.0), Point::new(50.0, 0.0)], &users, &radio);
        let first_user_with_interference = both - {
            // user of AP 1 alone with interference from AP 0
            let b = radio.bandwidth_hz;
            let noise = noise_power_watts(-174.0, b, 0.0);
            let p = radio.tx_power_w();
            let s = p * free_space_gain(0.03, 3.0);
            let i = p * free_space_gain(0.03, Point::new(0.0, 0.0).distance(Point::new(50.0, 3.0)));
            b * (1.0 + s / (noise + i)).log2()
        };
        assert!(first_user_with_interference < alone);
        assert!(first_user_with_interference > 0.0);
    }
}
