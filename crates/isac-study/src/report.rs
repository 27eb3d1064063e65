//! `report.md`: every number the paper quotes beside the reproduced one, with its CI.

use crate::experiment::{Experiment, Goal, PaperQuote, ReachEntry, Relation, matches, same_value};
use crate::output::{Value, metric};
use crate::plot::param_label;
use crate::runner::PointOutcome;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// Verdict of one comparison.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The paper's value lies in our 90 % CI (or the claim holds with the CI).
    WithinCi,
    /// Within ±30 % of the paper's value (or the claim holds for the estimate only).
    Within30,
    /// Outside ±30 % (or the claim fails).
    Outside,
}

impl Verdict {
    fn text(self, relation: Relation) -> &'static str {
        match (relation, self) {
            (Relation::Approx | Relation::Reduction, Verdict::WithinCi) => "paper value inside our 90 % CI",
            (Relation::Approx | Relation::Reduction, Verdict::Within30) => "within ±30 %",
            (Relation::Approx | Relation::Reduction, Verdict::Outside) => "**outside ±30 %**",
            (_, Verdict::WithinCi) => "holds (whole CI)",
            (_, Verdict::Within30) => "holds (estimate; CI overlaps)",
            (_, Verdict::Outside) => "**does not hold**",
        }
    }
}

/// One row of the report.
#[derive(Debug, Clone)]
pub struct Row {
    /// The claim.
    pub quote: String,
    /// Where (parameters and method).
    pub at: String,
    /// The paper's number, formatted with its relation.
    pub paper: String,
    /// Ours, formatted with its CI.
    pub ours: String,
    /// ours / paper (approximate claims).
    pub ratio: Option<f64>,
    /// The verdict.
    pub verdict: Verdict,
    /// The relation.
    pub relation: Relation,
}

/// Whether a metric is a fraction (printed in percent).
fn metric_is_fraction(metric: &str) -> bool {
    metric.starts_with("loss")
}

/// Whether a quote's numbers are fractions: a fraction metric, or a relative reduction.
fn is_fraction(metric: &str, relation: Relation) -> bool {
    metric_is_fraction(metric) || matches!(relation, Relation::Reduction | Relation::ReductionAtLeast)
}

fn fmt_number(x: f64, fraction: bool) -> String {
    if fraction {
        return format!("{:.3} %", 100.0 * x);
    }
    let a = x.abs();
    if a >= 100.0 {
        format!("{x:.1}")
    } else if a >= 1.0 {
        format!("{x:.3}")
    } else {
        format!("{x:.4}")
    }
}

fn fmt_value(v: &Value, fraction: bool) -> String {
    match v.ci {
        Some((lo, hi)) => format!(
            "{} [{}, {}]",
            fmt_number(v.value, fraction),
            fmt_number(lo, fraction),
            fmt_number(hi, fraction)
        ),
        None => fmt_number(v.value, fraction),
    }
}

fn approx_verdict(ours: &Value, paper: f64) -> Verdict {
    if ours.ci.is_some_and(|(lo, hi)| (lo..=hi).contains(&paper)) {
        Verdict::WithinCi
    } else if ((ours.value / paper) - 1.0).abs() <= 0.3 {
        Verdict::Within30
    } else {
        Verdict::Outside
    }
}

fn where_text(o: &PointOutcome, method: &str) -> String {
    let mut parts: Vec<String> = o.point.values.iter().map(|(n, v)| param_label(n, v)).collect();
    parts.push(method.to_string());
    parts.join(", ")
}

/// The cell that `quote.versus_*` compares `o`/`method` against.
fn versus<'a>(
    outcomes: &'a [PointOutcome],
    o: &PointOutcome,
    method: &str,
    quote: &PaperQuote,
) -> Vec<(&'a PointOutcome, &'a isac::montecarlo::CellSummary)> {
    let wanted: BTreeMap<String, toml::Value> = o
        .point
        .values
        .iter()
        .map(|(n, v)| (n.clone(), quote.versus_at.get(n).cloned().unwrap_or_else(|| v.clone())))
        .collect();
    let methods: Vec<&str> = if quote.versus_method.is_empty() {
        vec![method]
    } else {
        quote.versus_method.iter().map(String::as_str).collect()
    };
    outcomes
        .iter()
        .filter(|p| p.point.values.iter().all(|(n, v)| wanted.get(n).is_some_and(|w| same_value(w, v))))
        .flat_map(|p| p.cells.iter().filter(|c| methods.contains(&c.method.as_str())).map(move |c| (p, c)))
        .collect()
}

/// The rows of one experiment's quotes. A bound (<, >, ≥) over several points is reported
/// once per method, at its worst point.
pub fn rows(exp: &Experiment, outcomes: &[PointOutcome]) -> Vec<Row> {
    let mut all = Vec::new();
    for q in &exp.file.paper {
        let rows = quote_rows(q, outcomes);
        if matches!(q.relation, Relation::Approx | Relation::Reduction) {
            all.extend(rows.into_iter().map(|(r, _, _)| r));
            continue;
        }
        let mut methods: Vec<String> = Vec::new();
        for (_, m, _) in &rows {
            if !methods.contains(m) {
                methods.push(m.clone());
            }
        }
        for m in methods {
            let of_method: Vec<&(Row, String, f64)> = rows.iter().filter(|(_, rm, _)| *rm == m).collect();
            let n = of_method.len();
            // worst = closest to violating: largest for "<", smallest for ">" and "≥"
            let worst = of_method.into_iter().max_by(|a, b| {
                let key = |x: f64| if q.relation == Relation::Below { x } else { -x };
                key(a.2).total_cmp(&key(b.2))
            });
            if let Some((row, _, _)) = worst {
                let mut row = row.clone();
                if n > 1 {
                    row.at = format!("worst of {n} points: {}", row.at);
                }
                all.push(row);
            }
        }
    }
    all
}

/// Every matching cell of one quote: (row, method, compared value).
fn quote_rows(q: &PaperQuote, outcomes: &[PointOutcome]) -> Vec<(Row, String, f64)> {
    let mut rows = Vec::new();
    {
        let fraction = is_fraction(&q.metric, q.relation);
        for o in outcomes.iter().filter(|o| matches(&o.point, &q.at)) {
            for c in o.cells.iter().filter(|c| q.method.is_empty() || q.method.contains(&c.method)) {
                let Some(ours) = metric(o, c, &q.metric) else { continue };
                let at = where_text(o, &c.method);
                let row = |paper: String, ours: String, ratio, verdict| Row {
                    quote: q.quote.clone(),
                    at: at.clone(),
                    paper,
                    ours,
                    ratio,
                    verdict,
                    relation: q.relation,
                };
                match q.relation {
                    Relation::Approx => rows.push((
                        row(
                            format!("≈ {}", fmt_number(q.value, fraction)),
                            fmt_value(&ours, fraction),
                            Some(ours.value / q.value),
                            approx_verdict(&ours, q.value),
                        ),
                        c.method.clone(),
                        ours.value,
                    )),
                    Relation::Below | Relation::Above => {
                        let below = q.relation == Relation::Below;
                        let (lo, hi) = ours.ci.unwrap_or((ours.value, ours.value));
                        let holds = if below { ours.value < q.value } else { ours.value > q.value };
                        let holds_ci = if below { hi < q.value } else { lo > q.value };
                        let verdict = match (holds_ci, holds) {
                            (true, _) => Verdict::WithinCi,
                            (false, true) => Verdict::Within30,
                            _ => Verdict::Outside,
                        };
                        let sym = if below { "<" } else { ">" };
                        let r = row(
                            format!("{sym} {}", fmt_number(q.value, fraction)),
                            fmt_value(&ours, fraction),
                            None,
                            verdict,
                        );
                        rows.push((r, c.method.clone(), ours.value));
                    }
                    Relation::Reduction | Relation::ReductionAtLeast => {
                        let refs: Vec<f64> = versus(outcomes, o, &c.method, q)
                            .iter()
                            .filter_map(|(p, vc)| metric(p, vc, &q.metric))
                            .map(|v| v.value)
                            .collect();
                        let Some(reference) = refs.iter().copied().reduce(f64::min) else { continue };
                        let reduction = Value { value: 1.0 - ours.value / reference, ci: None };
                        let ours_text = format!(
                            "{} ({} vs {})",
                            fmt_number(reduction.value, true),
                            fmt_number(ours.value, metric_is_fraction(&q.metric)),
                            fmt_number(reference, metric_is_fraction(&q.metric))
                        );
                        let r = if q.relation == Relation::Reduction {
                            row(
                                format!("≈ {}", fmt_number(q.value, true)),
                                ours_text,
                                Some(reduction.value / q.value),
                                approx_verdict(&reduction, q.value),
                            )
                        } else {
                            let verdict =
                                if reduction.value >= q.value { Verdict::WithinCi } else { Verdict::Outside };
                            row(format!("≥ {}", fmt_number(q.value, true)), ours_text, None, verdict)
                        };
                        rows.push((r, c.method.clone(), reduction.value));
                    }
                }
            }
        }
    }
    rows
}

/// One experiment's section of the report: its results and how they were run.
pub struct Section<'a> {
    /// The experiment.
    pub exp: &'a Experiment,
    /// Its results.
    pub outcomes: &'a [PointOutcome],
    /// Its wall time, s.
    pub elapsed_s: f64,
    /// The seed it ran with.
    pub seed: u64,
    /// Trials per point.
    pub trials: u64,
}

/// The distinct values of `values`, in order, joined by `/`.
fn distinct(values: impl Iterator<Item = u64>) -> String {
    let mut v: Vec<u64> = Vec::new();
    for x in values {
        if !v.contains(&x) {
            v.push(x);
        }
    }
    v.iter().map(u64::to_string).collect::<Vec<_>>().join("/")
}

/// The whole `report.md`: the paper's quotes beside ours (when the experiments quote the
/// paper), then each experiment's `[[reach]]` and `[[compare]]` tables. `computed` says how
/// the trials were computed ("2 thread(s)", "merged from 4 part(s)").
pub fn markdown(sections: &[Section<'_>], computed: &str, command: &str) -> String {
    let trials = distinct(sections.iter().map(|s| s.trials));
    let seed = distinct(sections.iter().map(|s| s.seed));
    let mut md = String::new();
    let quotes = sections.iter().any(|s| !s.exp.file.paper.is_empty());
    let _ = writeln!(md, "# {}\n", if quotes { "Paper vs. reproduction" } else { "Results" });
    let _ = writeln!(
        md,
        "Generated by `{command}` (isac {}), {trials} trials per point, seed {seed}, {computed}.\n",
        env!("CARGO_PKG_VERSION")
    );
    if quotes {
        paper_markdown(&mut md, sections);
    }
    for s in sections {
        let f = &s.exp.file;
        if f.reach.is_empty() && f.compare.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## {} ({:.1} s)\n", section_title(s.exp), s.elapsed_s);
        for r in &f.reach {
            reach_markdown(&mut md, s.exp, s.outcomes, r);
        }
        for c in &f.compare {
            compare_markdown(&mut md, s.outcomes, c);
        }
    }
    md
}

fn section_title(exp: &Experiment) -> &str {
    if exp.file.experiment.title.is_empty() { exp.name() } else { &exp.file.experiment.title }
}

/// The paper's quotes beside ours, and their summary.
fn paper_markdown(md: &mut String, sections: &[Section<'_>]) {
    let _ = writeln!(
        md,
        "Every number quoted in Section IV of the paper, beside ours: the mean with its 90 % confidence \
         interval (normal approximation). The error distribution is heavy-tailed (a few mirror-solution \
         trials dominate the mean), so means move by ±10-30 % between seeds at 10⁴ trials; the CSV files \
         next to this report also give medians and percentiles. Verdicts: an approximate number is \
         *inside our CI*, *within ±30 %* or **outside**; a bound (<, >, ≥) *holds* for the whole CI, for \
         the estimate only, or **does not hold**.\n"
    );
    let mut all: Vec<Row> = Vec::new();
    for s in sections {
        let rows = rows(s.exp, s.outcomes);
        if rows.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## {} ({:.1} s)\n", section_title(s.exp), s.elapsed_s);
        let _ = writeln!(md, "| Claim | Point | Paper | Ours (mean [90 % CI]) | Ours / paper | Verdict |");
        let _ = writeln!(md, "|---|---|---|---|---|---|");
        for r in &rows {
            let ratio = r.ratio.map_or(String::new(), |x| format!("{x:.2}"));
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                r.quote,
                r.at,
                r.paper,
                r.ours,
                ratio,
                r.verdict.text(r.relation)
            );
        }
        md.push('\n');
        all.extend(rows);
    }
    let approx: Vec<&Row> =
        all.iter().filter(|r| matches!(r.relation, Relation::Approx | Relation::Reduction)).collect();
    let claims: Vec<&Row> =
        all.iter().filter(|r| !matches!(r.relation, Relation::Approx | Relation::Reduction)).collect();
    let _ = writeln!(md, "## Summary\n");
    let mut tally = |rows: &[&Row], what: &str, verdicts: [&str; 3]| {
        let count = |v: Verdict| rows.iter().filter(|r| r.verdict == v).count();
        let [ci, near, off] = verdicts;
        let _ = writeln!(
            md,
            "- {what}: {} in all; {ci}: {}; {near}: {}; {off}: {}.",
            rows.len(),
            count(Verdict::WithinCi),
            count(Verdict::Within30),
            count(Verdict::Outside)
        );
    };
    tally(
        &approx,
        "Approximate numbers",
        ["paper value inside our 90 % CI", "within ±30 %", "outside ±30 %"],
    );
    tally(
        &claims,
        "Bounds and qualitative claims",
        ["hold for the whole CI", "for the estimate only", "do not hold"],
    );
    md.push('\n');
}

/// `value [lo, hi] m` of a metric (as its CI allows).
fn fmt_metres(v: &Value) -> String {
    match v.ci {
        Some((lo, hi)) => {
            format!("{} [{}, {}] m", fmt_number(v.value, false), fmt_number(lo, false), fmt_number(hi, false))
        }
        None => format!("{} m", fmt_number(v.value, false)),
    }
}

/// A point's values of `names`, as legend text (`M = 4, J_max = 3`).
fn labels_of(o: &PointOutcome, names: &[String]) -> String {
    names.iter().filter_map(|n| o.point.value(n).map(|v| param_label(n, v))).collect::<Vec<_>>().join(", ")
}

/// Orders the values of one swept parameter: numbers by value, anything else by its place in
/// the sweep (`order`, the sweep's values).
fn value_order(
    a: Option<&toml::Value>,
    b: Option<&toml::Value>,
    order: &[toml::Value],
) -> std::cmp::Ordering {
    let num = |v: Option<&toml::Value>| match v {
        Some(toml::Value::Integer(i)) => Some(*i as f64),
        Some(toml::Value::Float(f)) => Some(*f),
        _ => None,
    };
    let place = |v: Option<&toml::Value>| v.and_then(|v| order.iter().position(|o| same_value(o, v)));
    match (num(a), num(b)) {
        (Some(x), Some(y)) => x.total_cmp(&y),
        _ => place(a).cmp(&place(b)),
    }
}

/// A metric's value as a table shows it: metres for errors, a plain number otherwise.
fn fmt_metric(name: &str, v: &Value) -> String {
    if name.starts_with("error_") || name.starts_with("peb_") {
        fmt_metres(v)
    } else {
        fmt_value(v, metric_is_fraction(name))
    }
}

/// A metric's name in a table cell's text (`los_fraction` → `LOS fraction`).
fn metric_name(name: &str) -> String {
    match name {
        "los_fraction" => "LOS fraction".into(),
        "nlos_detection" => "NLOS detection".into(),
        "los_false_exclusion" => "LOS false exclusion".into(),
        other => metric_short(other).replace('_', " "),
    }
}

/// A metric's short name in a table cell (`error_p90` → `p90`).
fn metric_short(name: &str) -> &str {
    name.strip_prefix("error_").unwrap_or(name)
}

/// A point of a `[[reach]]` group under one goal: the point, its values of the goal's metrics,
/// and its worst metric's upper CI bound over that metric's bound.
type GoalRow<'a> = (&'a PointOutcome, Vec<(&'a String, Value)>, f64);

/// One `[[reach]]` table: per group of `per` values and method, for each goal, the cheapest
/// point (in the order of `cheapest`) whose goal metrics are all below their bounds with their
/// whole 90 % CI, or the best point when none is. With `threshold_m` the goals are the mean's
/// and the median's below it.
fn reach_markdown(md: &mut String, exp: &Experiment, outcomes: &[PointOutcome], r: &ReachEntry) {
    let shown: Vec<&PointOutcome> = outcomes.iter().filter(|o| matches(&o.point, &r.filter)).collect();
    let mut groups: Vec<Vec<&PointOutcome>> = Vec::new();
    for o in &shown {
        let key = |p: &PointOutcome| r.per.iter().map(|n| p.point.value(n).cloned()).collect::<Vec<_>>();
        match groups.iter_mut().find(|g| key(g[0]) == key(o)) {
            Some(g) => g.push(o),
            None => groups.push(vec![o]),
        }
    }
    let goals = r.goals();
    reach_intro(md, r, &goals);
    let orders: Vec<Vec<toml::Value>> =
        r.cheapest.iter().map(|n| exp.sweep_values(n).unwrap_or_default()).collect();
    let methods = exp.methods.len() > 1;
    let mut header: Vec<String> = r.per.clone();
    if methods {
        header.push("method".into());
    }
    header.extend(goals.iter().map(|g| g.label.clone()));
    let _ = writeln!(md, "| {} |", header.join(" | "));
    let _ = writeln!(md, "|{}", "---|".repeat(header.len()));
    for g in &mut groups {
        g.sort_by(|a, b| {
            r.cheapest.iter().zip(&orders).fold(std::cmp::Ordering::Equal, |acc, (n, order)| {
                acc.then_with(|| value_order(a.point.value(n), b.point.value(n), order))
            })
        });
        for (mi, m) in exp.methods.iter().enumerate() {
            let mut row: Vec<String> = r
                .per
                .iter()
                .map(|n| g[0].point.value(n).map_or(String::new(), |v| param_label(n, v)))
                .collect();
            if methods {
                row.push(m.label.clone());
            }
            row.extend(goals.iter().map(|goal| reach_cell(g, mi, goal, r)));
            let _ = writeln!(md, "| {} |", row.join(" | "));
        }
    }
    md.push('\n');
}

/// The heading of a `[[reach]]` table and the sentence that says what its cells are (with its
/// goals listed when it has its own).
fn reach_intro(md: &mut String, r: &ReachEntry, goals: &[Goal]) {
    let _ = writeln!(md, "### {}\n", r.title);
    let per = r.per.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(" and ");
    let cheapest = r.cheapest.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", then ");
    match r.threshold_m {
        Some(threshold) if r.goals.is_empty() => {
            let _ = writeln!(
                md,
                "Per {per}: the cheapest point (fewest {cheapest} first) whose mean, and whose median, is below {} \
                 with its whole 90 % confidence interval; otherwise the best point of the range studied.\n",
                fmt_metres(&Value { value: threshold, ci: None })
            );
        }
        _ => {
            let _ = writeln!(
                md,
                "Per {per}, for each goal: the cheapest point ({cheapest} in the order of their sweeps, the first \
                 listed first) whose metrics of the goal are all below their bounds with their whole 90 % \
                 confidence interval; otherwise the best point of the range studied (the lowest upper CI bound of \
                 the goal's worst metric, relative to its bound).\n"
            );
            for g in goals {
                let terms: Vec<String> = g
                    .below
                    .iter()
                    .map(|(m, b)| format!("`{m}` < {}", fmt_metric(m, &Value { value: *b, ci: None })))
                    .collect();
                let _ = writeln!(md, "- {}: {}", g.label, terms.join(" and "));
            }
            md.push('\n');
        }
    }
}

/// The cell of `goal` for method `mi` over the points `group` (cheapest first): the first point
/// that reaches the goal, or the best one with "not reached".
fn reach_cell(group: &[&PointOutcome], mi: usize, goal: &Goal, r: &ReachEntry) -> String {
    // each point's values of the goal's metrics, and how far the worst of them is from its
    // bound (its upper CI bound over the bound)
    let rows: Vec<GoalRow<'_>> = group
        .iter()
        .filter_map(|o| {
            let c = o.cells.get(mi)?;
            let values: Vec<(&String, Value)> =
                goal.below.keys().map(|name| metric(o, c, name).map(|v| (name, v))).collect::<Option<_>>()?;
            let worst = values
                .iter()
                .map(|(name, v)| v.ci.map_or(v.value, |c| c.1) / goal.below[*name])
                .fold(f64::NEG_INFINITY, f64::max);
            Some((*o, values, worst))
        })
        .collect();
    let text = |o: &PointOutcome, values: &[(&String, Value)]| -> String {
        let shown = r.show.iter().filter_map(|name| {
            let v = metric(o, o.cells.get(mi)?, name)?;
            Some(format!("{} {}", metric_name(name), fmt_metric(name, &v)))
        });
        if goal.below.len() == 1 && r.show.is_empty() {
            return values.iter().map(|(name, v)| fmt_metric(name, v)).collect::<Vec<_>>().join("");
        }
        values
            .iter()
            .map(|(name, v)| format!("{} {}", metric_short(name), fmt_metric(name, v)))
            .chain(shown)
            .collect::<Vec<_>>()
            .join(", ")
    };
    if let Some((o, values, _)) = rows.iter().find(|(_, _, worst)| *worst < 1.0) {
        return format!("{}: {}", labels_of(o, &r.cheapest), text(o, values));
    }
    let best = rows.iter().min_by(|a, b| {
        if goal.below.len() == 1 { a.1[0].1.value.total_cmp(&b.1[0].1.value) } else { a.2.total_cmp(&b.2) }
    });
    match best {
        Some((o, values, _)) => {
            format!(
                "not reached in the range studied (best: {} at {})",
                text(o, values),
                labels_of(o, &r.cheapest)
            )
        }
        None => "no data".into(),
    }
}

/// One `[[compare]]` section: for every pair of values of the parameter, the metric at each
/// point of the baseline beside the same point of the alternative (rows for the points of the
/// filter), and a count over every point.
fn compare_markdown(md: &mut String, outcomes: &[PointOutcome], c: &crate::experiment::CompareEntry) {
    let _ = writeln!(md, "### {}\n", c.title);
    // each point's values of the other parameters, computed once (the pairs are matched by them)
    let others: Vec<Vec<(String, toml::Value)>> = outcomes
        .iter()
        .map(|o| o.point.values.iter().filter(|(n, _)| *n != c.parameter).cloned().collect())
        .collect();
    let is =
        |o: &PointOutcome, v: &toml::Value| o.point.value(&c.parameter).is_some_and(|x| same_value(x, v));
    let mut summary = Vec::new();
    // errors and bounds are lengths; other metrics (iterations, fractions) have no unit
    let in_metres = c.metric.starts_with("error_") || c.metric.starts_with("peb_");
    for [a, b] in &c.pairs {
        let (a_text, b_text) = (crate::output::value_text(a), crate::output::value_text(b));
        let mut rows = Vec::new();
        let (mut pairs, mut worse, mut worse_ci, mut better_ci) = (0, 0, 0, 0);
        let mut with_ci = false;
        for (bi, base) in outcomes.iter().enumerate().filter(|(_, o)| is(o, a)) {
            let key = &others[bi];
            let Some(alt) = outcomes.iter().zip(&others).find(|(o, k)| is(o, b) && *k == key).map(|(o, _)| o)
            else {
                continue;
            };
            for (cb, ca) in base.cells.iter().zip(&alt.cells) {
                let (Some(vb), Some(va)) = (metric(base, cb, &c.metric), metric(alt, ca, &c.metric)) else {
                    continue;
                };
                pairs += 1;
                let (b_lo, b_hi) = vb.ci.unwrap_or((vb.value, vb.value));
                let (a_lo, a_hi) = va.ci.unwrap_or((va.value, va.value));
                let exact = vb.ci.is_none() || va.ci.is_none();
                with_ci |= !exact;
                let verdict = if exact {
                    // a metric without a confidence interval (e.g. the mean iterations)
                    match va.value.total_cmp(&vb.value) {
                        std::cmp::Ordering::Greater => "larger (no CI)",
                        std::cmp::Ordering::Less => "smaller (no CI)",
                        std::cmp::Ordering::Equal => "equal",
                    }
                } else if a_lo > b_hi {
                    worse_ci += 1;
                    "**worse** (CIs disjoint)"
                } else if a_hi < b_lo {
                    better_ci += 1;
                    "better (CIs disjoint)"
                } else if va.value > vb.value {
                    "worse estimate, CIs overlap"
                } else {
                    "better or equal estimate, CIs overlap"
                };
                if va.value > vb.value {
                    worse += 1;
                }
                if matches(&base.point, &c.filter) {
                    let at = key.iter().map(|(n, v)| param_label(n, v)).collect::<Vec<_>>().join(", ");
                    let show = |v: &Value| if in_metres { fmt_metres(v) } else { fmt_value(v, false) };
                    rows.push(format!(
                        "| {at} | {} | {} | {:+.1} % | {verdict} |",
                        show(&vb),
                        show(&va),
                        100.0 * (va.value / vb.value - 1.0)
                    ));
                }
            }
        }
        let _ = writeln!(md, "**{b_text}** against **{a_text}** (`{}`):\n", c.metric);
        let _ = writeln!(md, "| point | {a_text} | {b_text} | change | verdict |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        for row in &rows {
            let _ = writeln!(md, "{row}");
        }
        md.push('\n');
        summary.push(if with_ci || pairs == 0 {
            format!(
                "- {b_text} vs. {a_text}: {pairs} points; worse estimate at {worse}, worse with disjoint 90 % CIs at \
                 {worse_ci}, better with disjoint CIs at {better_ci}."
            )
        } else {
            format!("- {b_text} vs. {a_text}: {pairs} points; larger at {worse}.")
        });
    }
    let _ = writeln!(md, "Over every point of the experiment (all budgets):\n");
    for line in summary {
        let _ = writeln!(md, "{line}");
    }
    md.push('\n');
}
