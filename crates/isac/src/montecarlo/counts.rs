//! The counts of a cell's trials, by who can make them: the edge server's own
//! ([`Diagnostics`]: what it knows from the reports and its solves), its tracker's
//! ([`TrackerEvents`]), and the world's ([`WorldCounts`]: what only the truth tells, such as
//! which links were blocked and which ranges were outliers), which the engine adds beside the
//! others occasion by occasion.

use crate::channel::inf::Link;
use crate::edge_server::{Diagnostics, Outcome, Step};
use crate::sensing::OccasionEvents;
use crate::tracking::tracker::TrackerEvents;
use serde::{Deserialize, Serialize};

/// Truth-based counts of a run's occasions, which only the world can make.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WorldCounts {
    /// ToA ranges more than 5 √CRLB from the true range (docs/beyond.md).
    pub toa_outliers: u32,
    /// Reports the world sensed from the per-subcarrier echo.
    pub sensed_reports: u32,
    /// Of those, reports over a factory hall's links in line of sight (docs/factory.md).
    pub los_reports: u32,
    /// Of a factory hall's reports over blocked links, those the edge server set aside in
    /// their own occasion's solve.
    pub nlos_excluded: u32,
    /// Reports over blocked links kept.
    pub nlos_kept: u32,
    /// Reports over links in LOS set aside (the false alarms).
    pub los_excluded: u32,
    /// A track's judged epochs whose error exceeded `track.loss_threshold_m` (docs/tracking.md).
    pub lost_epochs: u32,
}

impl WorldCounts {
    /// The world's counts of one occasion: its sensing events, and in a factory hall (`links`
    /// of the deployment, one per AP) the classification by the truth of the occasion's
    /// reports that the edge server set aside (`step`'s excluded) or kept.
    pub fn of_occasion(step: &Step, events: &OccasionEvents, links: &[Link]) -> Self {
        let mut c = WorldCounts {
            toa_outliers: events.toa_outliers,
            sensed_reports: events.reports,
            los_reports: events.los_reports,
            ..WorldCounts::default()
        };
        for (ap, l) in step.subset.iter().filter_map(|&ap| links.get(ap).map(|l| (ap, l))) {
            match (l.los, step.excluded.contains(&ap)) {
                (false, true) => c.nlos_excluded += 1,
                (false, false) => c.nlos_kept += 1,
                (true, true) => c.los_excluded += 1,
                (true, false) => {}
            }
        }
        c
    }

    /// The world's counts of every occasion of `outcome`, in order (`events` one per occasion).
    pub fn of_run(outcome: &Outcome, events: &[OccasionEvents], links: &[Link]) -> Vec<WorldCounts> {
        outcome.steps.iter().zip(events).map(|(step, e)| WorldCounts::of_occasion(step, e, links)).collect()
    }

    /// The sum of `counts`.
    pub fn total<'c>(counts: impl IntoIterator<Item = &'c WorldCounts>) -> WorldCounts {
        let mut sum = WorldCounts::default();
        for c in counts {
            sum.add(c);
        }
        sum
    }

    /// Adds another's counts.
    pub fn add(&mut self, o: &WorldCounts) {
        self.toa_outliers += o.toa_outliers;
        self.sensed_reports += o.sensed_reports;
        self.los_reports += o.los_reports;
        self.nlos_excluded += o.nlos_excluded;
        self.nlos_kept += o.nlos_kept;
        self.los_excluded += o.los_excluded;
        self.lost_epochs += o.lost_epochs;
    }

    /// The share of the sensed reports over links in LOS; `None` before any was sensed.
    pub fn los_fraction(&self) -> Option<f64> {
        ratio(self.los_reports, self.sensed_reports)
    }

    /// The share of the blocked reports the edge server set aside (by the world's truth);
    /// `None` without a blocked report.
    pub fn nlos_detection(&self) -> Option<f64> {
        ratio(self.nlos_excluded, self.nlos_excluded + self.nlos_kept)
    }

    /// The share of the reports in LOS the edge server set aside; `None` without one.
    pub fn los_false_exclusion(&self) -> Option<f64> {
        ratio(self.los_excluded, self.los_reports)
    }
}

/// a / b, or `None` when b = 0.
fn ratio(a: u32, b: u32) -> Option<f64> {
    (b > 0).then(|| f64::from(a) / f64::from(b))
}

/// A cell's counts: the edge server's, its tracker's and the world's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Counts {
    /// The edge server's diagnostics of its runs.
    pub server: Diagnostics,
    /// A track's gated fixes and filter restarts (docs/tracking.md).
    pub tracker: TrackerEvents,
    /// The world's truth-based counts.
    pub world: WorldCounts,
}

impl Counts {
    /// Adds another's counts.
    pub fn add(&mut self, o: &Counts) {
        self.server.add(&o.server);
        self.tracker.add(&o.tracker);
        self.world.add(&o.world);
    }
}

/// A method's run in one trial as the engine saw it: the edge server's outcome, and the
/// world's counts of each of its occasions (so that a truncated run keeps exactly its own).
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRun {
    /// The edge server's outcome.
    pub outcome: Outcome,
    /// The world's counts, one per occasion of the outcome.
    pub world: Vec<WorldCounts>,
}

impl TrialRun {
    /// The run that `outcome` was, its occasions' sensing `events` and the deployment's
    /// `links` (a factory hall's, else empty).
    pub fn new(outcome: Outcome, events: &[OccasionEvents], links: &[Link]) -> Self {
        let world = WorldCounts::of_run(&outcome, events, links);
        TrialRun { outcome, world }
    }

    /// The run this one would have been with budget `j` (exact where the method's truncation
    /// is, [`crate::edge_server::Method::truncation_exact`]).
    pub fn truncated(&self, j: u32) -> TrialRun {
        let outcome = self.outcome.truncated(j);
        let world = self.world[..(outcome.iterations as usize).min(self.world.len())].to_vec();
        TrialRun { outcome, world }
    }

    /// The run's counts (no tracker).
    pub fn counts(&self) -> Counts {
        Counts {
            server: self.outcome.diagnostics,
            tracker: TrackerEvents::default(),
            world: WorldCounts::total(&self.world),
        }
    }
}
