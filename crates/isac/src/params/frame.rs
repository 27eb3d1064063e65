//! Frame parameters (Section II-A): the frame, the resource grid and the sensing budget,
//! with J_max of eq. (1).

use super::MAX_ITERATIONS;
use crate::error::{Error, Result, check};
use serde::{Deserialize, Serialize};

/// Frame structure (Section II-A, eq. 1) and the resource grid (5G NR numerology 0).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameParams {
    /// T, frame duration, ms. Paper: 10.
    pub frame_ms: f64,
    /// F, time slots per frame. Paper: 10.
    pub slots_per_frame: u32,
    /// N_RB, resource blocks over the bandwidth. Paper: 106.
    pub n_rb: u32,
    /// Subcarriers per RB. 5G NR: 12.
    pub subcarriers_per_rb: u32,
    /// OFDM symbols per RB (one slot). 5G NR numerology 0: 14.
    pub symbols_per_rb: u32,
    /// T_s, sensing period of one iteration, ms. Paper: 1.
    pub sensing_ms: f64,
    /// T_L, localization-feedback period of one iteration, ms. Paper: 0 (Figs. 3-4), 0..5 (Fig. 5).
    pub feedback_ms: f64,
    /// T_c, time budget of the sensing process, ms; absent means T_c = T (Section IV).
    pub budget_ms: Option<f64>,
    /// F_S, slots spanned by one sensing iteration. Paper: 1.
    pub slots_per_iteration: u32,
    /// J_max given directly (Figs. 3-4); absent means eq. (1) from T_c, T_s and T_L.
    pub j_max: Option<u32>,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams {
            frame_ms: 10.0,
            slots_per_frame: 10,
            n_rb: 106,
            subcarriers_per_rb: 12,
            symbols_per_rb: 14,
            sensing_ms: 1.0,
            feedback_ms: 0.0,
            budget_ms: None,
            slots_per_iteration: 1,
            j_max: None,
        }
    }
}

impl FrameParams {
    /// R, resource elements per RB (168 in 5G NR).
    pub fn res_per_rb(&self) -> u32 {
        self.subcarriers_per_rb * self.symbols_per_rb
    }

    /// T_c, ms.
    pub fn budget(&self) -> f64 {
        self.budget_ms.unwrap_or(self.frame_ms)
    }

    /// J_max: given directly, or eq. (1), ⌊T_c / (T_s + T_L)⌋. Zero is an error, and so is
    /// more than [`MAX_ITERATIONS`].
    pub fn j_max(&self) -> Result<u32> {
        if let Some(j) = self.j_max {
            check::within("frame.j_max", j as u64, 1, MAX_ITERATIONS as u64)?;
            return Ok(j);
        }
        let j = max_iterations(self.budget(), self.sensing_ms, self.feedback_ms);
        if j > MAX_ITERATIONS {
            return Err(Error::invalid(
                "frame.budget_ms",
                self.budget(),
                format!("gives J_max = {j} sensing iterations, more than {MAX_ITERATIONS}"),
            ));
        }
        if j == 0 {
            return Err(Error::invalid(
                "frame.budget_ms",
                self.budget(),
                format!(
                    "the time budget T_c holds no sensing iteration of T_s + T_L = {} ms (J_max = 0)",
                    self.sensing_ms + self.feedback_ms
                ),
            ));
        }
        Ok(j)
    }

    /// Checks the frame parameters on their own; errors name the parameter (`frame.…`).
    pub fn validate(&self) -> Result<()> {
        check::positive("frame.frame_ms", self.frame_ms)?;
        check::at_least("frame.slots_per_frame", self.slots_per_frame as u64, 1)?;
        check::at_least("frame.n_rb", self.n_rb as u64, 1)?;
        check::at_least("frame.subcarriers_per_rb", self.subcarriers_per_rb as u64, 1)?;
        check::at_least("frame.symbols_per_rb", self.symbols_per_rb as u64, 1)?;
        check::positive("frame.sensing_ms", self.sensing_ms)?;
        check::non_negative("frame.feedback_ms", self.feedback_ms)?;
        if let Some(b) = self.budget_ms {
            check::positive("frame.budget_ms", b)?;
        }
        check::at_least("frame.slots_per_iteration", self.slots_per_iteration as u64, 1)?;
        check::not_above(
            "frame.slots_per_iteration",
            self.slots_per_iteration.into(),
            "frame.slots_per_frame",
            self.slots_per_frame.into(),
        )?;
        self.j_max().map(|_| ())
    }
}

/// Eq. (1): J_max = ⌊T_c / (T_s + T_L)⌋ (any consistent time unit).
///
/// A relative slack of 1e-9 absorbs binary rounding (e.g. 0.3 / 0.1 = 2.999…96 counts as 3).
pub fn max_iterations(budget: f64, sensing: f64, feedback: f64) -> u32 {
    let ratio = budget / (sensing + feedback);
    if !ratio.is_finite() || ratio < 0.0 {
        return 0;
    }
    (ratio * (1.0 + 1e-9)).floor().min(u32::MAX as f64) as u32
}
