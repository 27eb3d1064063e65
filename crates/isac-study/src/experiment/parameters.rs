//! Scenario parameters by their dotted paths: setting one in a table, dotted keys expanded,
//! the schema of every parameter with its default, unknown names caught with a "did you mean",
//! and a scenario resolved from a table of overrides.

use super::file::Variant;
use crate::{Context, Result, bail};
use isac::scenario::Scenario;
use std::collections::BTreeMap;

/// Sets `path` (dotted) in `table` to `value`, creating intermediate tables.
pub fn set_path(table: &mut toml::Table, path: &str, value: toml::Value) -> Result<()> {
    let mut parts = path.split('.').peekable();
    let mut current = table;
    while let Some(part) = parts.next() {
        if part.is_empty() {
            bail!("parameter path `{path}` has an empty component");
        }
        if parts.peek().is_none() {
            current.insert(part.to_string(), value);
            return Ok(());
        }
        let entry = current.entry(part.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        current = match entry {
            toml::Value::Table(t) => t,
            _ => bail!("parameter path `{path}`: `{part}` is a value, not a section"),
        };
    }
    Ok(())
}

/// A table whose keys may be dotted (`{"channel.antennas": 4}`, as a dict from Python or JSON
/// spells TOML's dotted keys) as the nested table TOML means by them (`[channel] antennas = 4`),
/// at every depth (tables inside arrays too). A parameter given twice (dotted and nested, or
/// a value where a section is needed) is an error naming it.
pub fn expand_dotted_keys(given: toml::Table) -> Result<toml::Table> {
    fn value(v: toml::Value, at: &str) -> Result<toml::Value> {
        Ok(match v {
            toml::Value::Table(t) => toml::Value::Table(table(t, at)?),
            toml::Value::Array(items) => toml::Value::Array(
                items
                    .into_iter()
                    .enumerate()
                    .map(|(i, v)| value(v, &format!("{at}[{i}]")))
                    .collect::<Result<_>>()?,
            ),
            other => other,
        })
    }
    fn insert(dst: &mut toml::Table, parts: &[&str], v: toml::Value, full: &str) -> Result<()> {
        let Some((first, rest)) = parts.split_first() else {
            bail!("parameter `{full}` has an empty component");
        };
        if first.is_empty() {
            bail!("parameter `{full}` has an empty component");
        }
        if rest.is_empty() {
            return match (dst.get_mut(*first), v) {
                (None, v) => {
                    dst.insert(first.to_string(), v);
                    Ok(())
                }
                (Some(toml::Value::Table(old)), toml::Value::Table(new)) => new
                    .into_iter()
                    .try_for_each(|(k, v)| insert(old, &[k.as_str()], v, &format!("{full}.{k}"))),
                _ => bail!("parameter `{full}` is given twice (as a dotted key and inside its section)"),
            };
        }
        match dst.entry(first.to_string()).or_insert_with(|| toml::Value::Table(toml::Table::new())) {
            toml::Value::Table(t) => insert(t, rest, v, full),
            _ => bail!("parameter `{full}`: `{first}` is given as a value, not as a section"),
        }
    }
    fn table(t: toml::Table, at: &str) -> Result<toml::Table> {
        let mut out = toml::Table::new();
        for (k, v) in t {
            let full = if at.is_empty() { k.clone() } else { format!("{at}.{k}") };
            let v = value(v, &full)?;
            let parts: Vec<&str> = k.split('.').collect();
            insert(&mut out, &parts, v, &full)?;
        }
        Ok(out)
    }
    table(given, "")
}

/// Merges `overrides` into `base` recursively.
fn merge(base: &mut toml::Table, overrides: &toml::Table) {
    for (k, v) in overrides {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

/// Every scenario parameter, as a table of defaults (optional ones filled in).
fn schema() -> toml::Table {
    let mut full = Scenario::default();
    full.frame.budget_ms = Some(full.frame.frame_ms);
    full.frame.j_max = Some(10);
    full.radio.numerology = Some(0);
    full.sensing.music_subband = Some(2);
    full.sensing.music_decimation = Some(1);
    full.sensing.max_range_m = Some(1.0);
    full.deployment.ap_height_m = Some(1.5);
    full.deployment.target_height_m = Some(1.5);
    full.channel.clutter_density = Some(0.2);
    full.channel.clutter_size_m = Some(10.0);
    full.channel.clutter_height_m = Some(2.0);
    full.channel.machine_size_m = Some(10.0);
    full.channel.machines = vec![[0.0, 0.0, 1.0, 1.0, 1.0]];
    full.channel.hall_plan = Some("plan.csv".into());
    full.estimator.robust_tuning = Some(1.345);
    full.estimator.los_ratio_min = Some(0.5);
    full.track.epoch_ms = Some(full.frame.frame_ms);
    toml::Table::try_from(full).unwrap_or_default()
}

/// Every scenario parameter: its dotted path and its default (`None` for the optional ones,
/// absent by default: `frame.budget_ms` and `frame.j_max`), in the schema's order.
pub fn parameters() -> Vec<(String, Option<toml::Value>)> {
    let defaults: BTreeMap<String, toml::Value> =
        leaves(&toml::Table::try_from(Scenario::default()).unwrap_or_default()).into_iter().collect();
    leaves(&schema())
        .into_iter()
        .map(|(path, _)| {
            let default = defaults.get(&path).cloned();
            (path, default)
        })
        .collect()
}

/// The valid name closest to `wrong`, if it is close enough to be a likely typo.
pub fn nearest<'a>(wrong: &str, valid: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let wrong = wrong.to_lowercase();
    valid
        .into_iter()
        .map(|v| (strsim::jaro_winkler(&wrong, &v.to_lowercase()), v))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, v)| v)
}

fn unknown_key_error(path: &str, key: &str, level: &toml::Table) -> crate::Error {
    let valid: Vec<&str> = level.keys().map(String::as_str).collect();
    let full = if path.is_empty() { key.to_string() } else { format!("{path}.{key}") };
    let prefix = if path.is_empty() { String::new() } else { format!("{path}.") };
    match nearest(key, valid.iter().copied()) {
        Some(v) => crate::err!("unknown parameter `{full}`: did you mean `{prefix}{v}`?"),
        None => crate::err!("unknown parameter `{full}`: valid here are {}", valid.join(", ")),
    }
}

/// Checks that every key of `user` names a scenario parameter (or section), recursively.
fn check_keys(user: &toml::Table, schema: &toml::Table, path: &str) -> Result<()> {
    for (key, value) in user {
        let Some(expected) = schema.get(key) else {
            return Err(unknown_key_error(path, key, schema));
        };
        let here = if path.is_empty() { key.clone() } else { format!("{path}.{key}") };
        match (value, expected) {
            (toml::Value::Table(u), toml::Value::Table(s)) => check_keys(u, s, &here)?,
            (toml::Value::Table(_), _) => bail!("parameter `{here}` is a value, not a section"),
            (_, toml::Value::Table(s)) => {
                bail!(
                    "`{here}` is a section; give one of its parameters: {}",
                    s.keys().cloned().collect::<Vec<_>>().join(", ")
                )
            }
            _ => {}
        }
    }
    Ok(())
}

/// Checks that a dotted path names a scenario parameter (a leaf).
pub fn check_parameter_path(path: &str) -> Result<()> {
    let schema = schema();
    let mut level = &schema;
    let mut walked = String::new();
    for part in path.split('.') {
        let Some(v) = level.get(part) else {
            return Err(unknown_key_error(&walked, part, level));
        };
        walked = if walked.is_empty() { part.to_string() } else { format!("{walked}.{part}") };
        match v {
            toml::Value::Table(t) => level = t,
            _ if walked == path => return Ok(()),
            _ => bail!("parameter path `{path}`: `{walked}` is a value, not a section"),
        }
    }
    bail!("`{path}` is a section, not a parameter")
}

/// Adds a "did you mean" to serde's `unknown field` and `unknown variant` messages.
pub fn with_suggestion(message: &str) -> String {
    let Some(rest) =
        message.split("unknown field `").nth(1).or_else(|| message.split("unknown variant `").nth(1))
    else {
        return message.to_string();
    };
    let Some((wrong, rest)) = rest.split_once('`') else { return message.to_string() };
    let valid: Vec<&str> = rest.split('`').skip(1).step_by(2).collect();
    match nearest(wrong, valid) {
        Some(v) => format!("{message}\ndid you mean `{v}`?"),
        None => message.to_string(),
    }
}

/// The scenario given by `overrides` of the paper's defaults.
pub fn scenario_from(overrides: &toml::Table) -> Result<Scenario> {
    check_keys(overrides, &schema(), "")?;
    let defaults = toml::Table::try_from(Scenario::default()).context("serialising the defaults")?;
    let with = |overrides: &toml::Table| {
        let mut table = defaults.clone();
        merge(&mut table, overrides);
        let mut scenario = toml::Value::Table(table).try_into::<Scenario>()?;
        scenario.follow_numerology(|path| lookup(overrides, path).is_some());
        Ok::<Scenario, toml::de::Error>(scenario)
    };
    let mut scenario = with(overrides).map_err(|e| {
        // name the parameter: the first override that fails on its own
        let culprit = leaves(overrides).into_iter().find(|(path, value)| {
            let mut one = toml::Table::new();
            set_path(&mut one, path, value.clone()).is_ok() && with(&one).is_err()
        });
        let message = with_suggestion(e.message());
        match culprit {
            Some((path, value)) => crate::err!("invalid parameter `{path}` = {value}: {message}"),
            None => crate::err!("{message}"),
        }
        .context("in [scenario]")
    })?;
    crate::hall_plan::load_plan(&mut scenario)?;
    Ok(scenario)
}

/// The value at dotted `path` of a table, if there is one.
fn lookup<'a>(table: &'a toml::Table, path: &str) -> Option<&'a toml::Value> {
    let (head, rest) = match path.split_once('.') {
        Some((h, r)) => (h, Some(r)),
        None => (path, None),
    };
    match (table.get(head)?, rest) {
        (v, None) => Some(v),
        (toml::Value::Table(t), Some(r)) => lookup(t, r),
        _ => None,
    }
}

/// The (dotted path, value) leaves of a table.
pub(super) fn leaves(t: &toml::Table) -> Vec<(String, toml::Value)> {
    Variant { label: String::new(), set: t.clone() }.assignments()
}
