//! An experiment file resolved: its methods and sweeps checked, every name its plots, quotes,
//! reach and compare tables give checked against the sweeps, and the grid of points built, each
//! scenario validated with its methods.

use super::file::{ExperimentFile, MethodEntry, ReachEntry, SweepEntry, Variant};
use super::parameters::{check_parameter_path, nearest, scenario_from, set_path, with_suggestion};
use super::{Experiment, MAX_POINTS, METRICS, Point};
use crate::{Context, Result, bail};
use isac::edge_server::Method;
use std::collections::BTreeMap;

impl Experiment {
    /// Parses and resolves an experiment file; every point is validated.
    pub fn parse(source: &str, origin: &str) -> Result<Experiment> {
        let file: ExperimentFile = toml::from_str(source)
            .map_err(|e| crate::err!("{}", with_suggestion(&e.to_string())))
            .with_context(|| format!("reading {origin}"))?;
        Experiment::resolve(file, source.to_string())
    }

    /// Resolves a parsed file.
    pub fn resolve(file: ExperimentFile, source: String) -> Result<Experiment> {
        if file.experiment.trials == 0 {
            bail!("invalid parameter `experiment.trials` = 0: must be >= 1");
        }
        file.experiment.storage(file.experiment.trials)?;
        let base = scenario_from(&file.scenario)?;
        let methods = resolve_methods(&file)?;
        check_sweeps(&file.sweep)?;
        check_references(&file)?;
        let points = grid(&file, &methods)?;
        Ok(Experiment { file, source, base, methods, points })
    }
}

/// The file's methods (the proposed one when it names none), with distinct labels.
fn resolve_methods(file: &ExperimentFile) -> Result<Vec<Method>> {
    let methods = if file.methods.is_empty() {
        vec![Method::proposed(1)]
    } else {
        file.methods.iter().map(MethodEntry::resolve).collect::<Result<Vec<_>>>()?
    };
    let mut labels: Vec<&str> = methods.iter().map(|m| m.label.as_str()).collect();
    labels.sort_unstable();
    if let Some(w) = labels.windows(2).find(|w| w[0] == w[1]) {
        bail!("two methods are labelled \"{}\"; give them distinct `label`s", w[0]);
    }
    Ok(methods)
}

/// Every sweep's parameter (or variants) valid, and no parameter swept twice.
fn check_sweeps(sweeps: &[SweepEntry]) -> Result<()> {
    for s in sweeps {
        match &s.variants {
            None => {
                check_sweep_path(&s.parameter).with_context(|| format!("in [[sweep]] `{}`", s.parameter))?
            }
            Some(variants) => check_variants(&s.parameter, variants, sweeps)?,
        }
    }
    let mut sorted: Vec<&str> = sweeps.iter().map(|s| s.parameter.as_str()).collect();
    sorted.sort_unstable();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        bail!("`{}` is swept twice: give each parameter one [[sweep]]", w[0]);
    }
    Ok(())
}

/// Every swept name the plots, paper quotes, reach and compare tables give is swept, and
/// their metrics and goals are valid.
fn check_references(file: &ExperimentFile) -> Result<()> {
    let swept: Vec<&str> = file.sweep.iter().map(|s| s.parameter.as_str()).collect();
    let must_be_swept = |name: &str, place: &str| must_be_swept(&swept, name, place);
    for p in &file.plots {
        if let Some(x) = &p.x {
            must_be_swept(x, &format!("plot `{}`", p.name))?;
        }
        for r in &p.reference {
            match (r.x, r.y) {
                (Some(v), None) | (None, Some(v)) if v.is_finite() => {}
                _ => bail!(
                    "plot `{}`: reference \"{}\" needs one finite `x` (a vertical line) or `y` (a horizontal one)",
                    p.name,
                    r.label
                ),
            }
        }
        for k in p.filter.keys() {
            must_be_swept(k, &format!("plot `{}` filter", p.name))?;
        }
    }
    for q in &file.paper {
        for k in q.at.keys().chain(q.versus_at.keys()) {
            must_be_swept(k, &format!("paper quote \"{}\"", q.quote))?;
        }
    }
    for r in &file.reach {
        let place = format!("reach \"{}\"", r.title);
        for k in r.per.iter().chain(&r.cheapest).chain(r.filter.keys()) {
            must_be_swept(k, &place)?;
        }
        check_reach(r, &place)?;
    }
    for c in &file.compare {
        let place = format!("compare \"{}\"", c.title);
        for k in std::iter::once(&c.parameter).chain(c.filter.keys()) {
            must_be_swept(k, &place)?;
        }
        check_metric(&c.metric, &place)?;
    }
    Ok(())
}

/// `name` (given at `place`) is one of the `swept` parameters, or an error that lists them.
fn must_be_swept(swept: &[&str], name: &str, place: &str) -> Result<()> {
    if swept.contains(&name) {
        return Ok(());
    }
    let hint =
        nearest(name, swept.iter().copied()).map(|v| format!("; did you mean `{v}`?")).unwrap_or_default();
    if swept.is_empty() {
        bail!("{place}: `{name}` is not a swept parameter (this file sweeps nothing)");
    }
    bail!("{place}: `{name}` is not a swept parameter (swept: {}){hint}", swept.join(", "))
}

/// `metric` (given at `place`) is one of [`METRICS`].
fn check_metric(metric: &str, place: &str) -> Result<()> {
    if !METRICS.contains(&metric) {
        bail!("{place}: unknown metric `{metric}` (one of {:?})", METRICS);
    }
    Ok(())
}

/// A reach table's target: `threshold_m` or goals, each goal with valid metrics and bounds, and
/// valid metrics to show.
fn check_reach(r: &ReachEntry, place: &str) -> Result<()> {
    match (r.threshold_m, r.goals.is_empty()) {
        (Some(t), true) if !(t.is_finite() && t > 0.0) => {
            bail!("{place}: threshold_m = {t} must be a finite number > 0")
        }
        (Some(_), true) => {}
        (Some(_), false) => bail!("{place}: give `threshold_m` or `goals`, not both"),
        (None, true) => bail!("{place}: needs `threshold_m` or a non-empty `goals` list"),
        (None, false) => {}
    }
    for g in &r.goals {
        if g.below.is_empty() {
            bail!("{place}: goal \"{}\" has no metric in `below`", g.label);
        }
        for (m, bound) in &g.below {
            check_metric(m, &format!("{place}: goal \"{}\"", g.label))?;
            if !(bound.is_finite() && *bound > 0.0) {
                bail!(
                    "{place}: goal \"{}\": the bound of `{m}` = {bound} must be a finite number > 0",
                    g.label
                );
            }
        }
    }
    for m in &r.show {
        check_metric(m, &format!("{place}: `show`"))?;
    }
    Ok(())
}

/// The sweeps' grid (the first sweep varying slowest), each point's scenario resolved and
/// validated with its methods.
fn grid(file: &ExperimentFile, methods: &[Method]) -> Result<Vec<Point>> {
    let axes: Vec<(String, Vec<toml::Value>)> =
        file.sweep.iter().map(|s| Ok((s.parameter.clone(), s.values()?))).collect::<Result<_>>()?;
    let total = axes.iter().try_fold(1usize, |acc, (_, v)| acc.checked_mul(v.len())).unwrap_or(usize::MAX);
    if total > MAX_POINTS {
        bail!("the sweeps make {total} points, more than {MAX_POINTS}: split the experiment");
    }
    (0..total).map(|index| point(file, methods, &axes, index)).collect()
}

/// Point `index` of the grid of `axes`: its swept values, the scenario they make with the
/// file's overrides, and the methods with a sweep of [`METHOD_RBS`] applied.
fn point(
    file: &ExperimentFile,
    methods: &[Method],
    axes: &[(String, Vec<toml::Value>)],
    index: usize,
) -> Result<Point> {
    let mut rest = index;
    let mut values = Vec::with_capacity(axes.len());
    for (name, vals) in axes.iter().rev() {
        values.push((name.clone(), vals[rest % vals.len()].clone()));
        rest /= vals.len();
    }
    values.reverse();
    let mut overrides = file.scenario.clone();
    for ((name, v), sweep) in values.iter().zip(&file.sweep) {
        match &sweep.variants {
            None => set_path(&mut overrides, name, v.clone())?,
            Some(variants) => {
                let label = v.as_str().unwrap_or_default();
                if let Some(variant) = variants.iter().find(|x| x.label == label) {
                    for (path, value) in variant.assignments() {
                        set_path(&mut overrides, &path, value)?;
                    }
                }
            }
        }
    }
    let describe = || {
        if values.is_empty() {
            return "in [scenario]".to_string();
        }
        let at: Vec<String> = values.iter().map(|(n, v)| format!("{n} = {v}")).collect();
        format!("at sweep point {}", at.join(", "))
    };
    let mut point_methods = methods.to_vec();
    if let Some(rbs) = take_method_rbs(&mut overrides).with_context(describe)? {
        for m in &mut point_methods {
            m.rbs_per_ap = rbs;
        }
    }
    let scenario = scenario_from(&overrides).with_context(describe)?;
    let spec = isac::montecarlo::PointSpec::new(scenario.clone(), point_methods.clone());
    spec.validate().with_context(describe)?;
    let j_max = scenario.frame.j_max()?;
    Ok(Point { index, values, scenario, j_max, methods: point_methods })
}

/// The one sweepable parameter that is not the scenario's: every method's RBs per AP (ρ/K) at
/// the point (a study that needs more pilots on some carriers than on others).
pub const METHOD_RBS: &str = "method.rbs_per_ap";

/// `path`, a scenario parameter or [`METHOD_RBS`].
fn check_sweep_path(path: &str) -> Result<()> {
    if path == METHOD_RBS { Ok(()) } else { check_parameter_path(path) }
}

/// Takes [`METHOD_RBS`] out of a point's overrides: the RBs per AP its methods use, if given.
fn take_method_rbs(overrides: &mut toml::Table) -> Result<Option<u32>> {
    let Some(toml::Value::Table(method)) = overrides.get_mut("method") else { return Ok(None) };
    let value = method.remove("rbs_per_ap");
    if method.is_empty() {
        overrides.remove("method");
    }
    match value {
        None => Ok(None),
        Some(toml::Value::Integer(r)) if (1..=i64::from(u32::MAX)).contains(&r) => Ok(Some(r as u32)),
        Some(other) => bail!("`{METHOD_RBS}` = {other}: RBs per AP must be an integer >= 1"),
    }
}

/// Checks a variants sweep: a name without a dot, distinct labels, valid parameter paths that
/// no other sweep varies.
fn check_variants(name: &str, variants: &[Variant], sweeps: &[SweepEntry]) -> Result<()> {
    let place = format!("in [[sweep]] `{name}`");
    if name.contains('.') || name.is_empty() {
        bail!(
            "{place}: a sweep of variants names its axis without a dot (e.g. `ranging`); `{name}` looks like a scenario parameter"
        );
    }
    let mut labels: Vec<&str> = variants.iter().map(|v| v.label.as_str()).collect();
    labels.sort_unstable();
    if let Some(w) = labels.windows(2).find(|w| w[0] == w[1]) {
        bail!("{place}: two variants are labelled \"{}\"", w[0]);
    }
    for v in variants {
        for (path, _) in v.assignments() {
            check_sweep_path(&path).with_context(|| format!("{place}, variant \"{}\"", v.label))?;
            if sweeps.iter().any(|s| s.variants.is_none() && s.parameter == path) {
                bail!(
                    "{place}, variant \"{}\": `{path}` is also swept by its own [[sweep]]; set it in one place",
                    v.label
                );
            }
        }
    }
    Ok(())
}

/// Whether two TOML values denote the same parameter value (integers equal floats).
pub fn same_value(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Integer(x), toml::Value::Float(y))
        | (toml::Value::Float(y), toml::Value::Integer(x)) => (*x as f64) == *y,
        _ => a == b,
    }
}

/// Whether a point matches a filter (`value` or a list of accepted values per parameter).
pub fn matches(point: &Point, filter: &BTreeMap<String, toml::Value>) -> bool {
    filter.iter().all(|(name, wanted)| {
        let Some(v) = point.value(name) else { return false };
        match wanted {
            toml::Value::Array(options) => options.iter().any(|o| same_value(o, v)),
            w => same_value(w, v),
        }
    })
}
