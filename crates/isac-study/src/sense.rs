//! `isac sense`: the AP's sensing on CSI from a NumPy archive (docs/csi.md), written as the
//! reports `isac localize` reads.
//!
//! The archive (`np.savez` or `np.savez_compressed`) holds:
//! - `csi`, complex128, shape (R, M, n, L) (or (M, n, L) for one report): each report's REs
//!   with the pilot symbols removed, √W (`isac.Sensor.shape(rbs)` gives (M, n, L));
//! - `ap`, integers, shape (R,): the AP of each report;
//! - optional: `rbs` (an integer, default 1: the RBs of every report's layout), `noise_w`
//!   (a float or shape (R,), W per RE; default the scenario's σ²), `axis_rad` (shape (R,), the
//!   APs' array axes, rad; default 0), `aps` (float, shape (N, 2), the AP positions, m).

use crate::{Context, Result, bail, err};
use isac::geometry::Point;
use isac::report::RangeReport;
use isac::scenario::Scenario;
use isac::sensing::csi::{Complex64, Csi};
use isac::sensing::{EchoScratch, Sensor};
use isac::weights::WeightModel;
use ndarray::{ArrayD, IxDyn};
use ndarray_npy::NpzReader;
use std::path::Path;

/// The contents of an archive for `isac sense`, checked.
#[derive(Debug, Clone)]
pub struct SenseInput {
    /// One CSI per report (its `noise_w` the archive's or the scenario's).
    pub csi: Vec<Csi>,
    /// The AP of each report.
    pub ap: Vec<usize>,
    /// The RBs of the layout.
    pub rbs: u32,
    /// The array axis of each report's AP, rad.
    pub axis_rad: Vec<f64>,
    /// The AP positions, m, when the archive gives them.
    pub aps: Option<Vec<Point>>,
}

/// The shape and element size (bytes) an .npy entry's header declares, read from its first
/// bytes only (format versions 1 to 3; a header above 1 MiB is refused).
fn npy_header(mut r: impl std::io::Read) -> std::result::Result<(Vec<u64>, u64), String> {
    let mut lead = [0u8; 8];
    r.read_exact(&mut lead).map_err(|e| format!("no .npy header: {e}"))?;
    if &lead[..6] != b"\x93NUMPY" {
        return Err("not an .npy array (no magic string)".into());
    }
    let len = match lead[6] {
        1 => {
            let mut b = [0u8; 2];
            r.read_exact(&mut b).map_err(|e| e.to_string())?;
            u64::from(u16::from_le_bytes(b))
        }
        2 | 3 => {
            let mut b = [0u8; 4];
            r.read_exact(&mut b).map_err(|e| e.to_string())?;
            u64::from(u32::from_le_bytes(b))
        }
        v => return Err(format!(".npy format version {v} unsupported")),
    };
    if len > 1 << 20 {
        return Err(format!("an .npy header of {len} bytes"));
    }
    let mut header = vec![0u8; len as usize];
    r.read_exact(&mut header).map_err(|e| format!("a truncated .npy header: {e}"))?;
    let header = String::from_utf8_lossy(&header);
    let field = |key: &str| header.split_once(key).map(|(_, rest)| rest.trim_start_matches([' ', ':']));
    let descr = field("'descr'").and_then(|v| v.strip_prefix('\'')).and_then(|v| v.split('\'').next());
    let size = descr
        .and_then(|d| d.trim_start_matches(|c: char| !c.is_ascii_digit()).parse::<u64>().ok())
        .ok_or_else(|| format!("no element size in the .npy header {header:?}"))?;
    let shape = field("'shape'")
        .and_then(|v| v.strip_prefix('('))
        .and_then(|v| v.split(')').next())
        .ok_or_else(|| format!("no shape in the .npy header {header:?}"))?;
    let dims = shape
        .split(',')
        .map(str::trim)
        .filter(|d| !d.is_empty())
        .map(|d| d.parse::<u64>().map_err(|_| format!("a shape of ({shape})")))
        .collect::<std::result::Result<Vec<_>, _>>()?;
    Ok((dims, size))
}

/// Checks, before anything is allocated for it, that the array `name` of the archive `path`
/// holds what its header declares and fits in the memory this machine has: a header that
/// claims more than its entry holds, or more than the machine can hold, is an error naming the
/// array, never an abort.
fn check_size(path: &Path, name: &str, file: &str) -> Result<()> {
    let f = std::fs::File::open(path).with_context(|| format!("reading {file}"))?;
    let mut zip = zip::ZipArchive::new(f).map_err(|e| err!("{file}: not a NumPy .npz archive: {e}"))?;
    let entry_name =
        if zip.index_for_name(name).is_some() { name.to_string() } else { format!("{name}.npy") };
    let entry = zip.by_name(&entry_name).map_err(|e| err!("{file}: `{name}`: {e}"))?;
    let declared = entry.size();
    let (dims, size) = npy_header(entry).map_err(|e| err!("invalid parameter `{name}` in {file}: {e}"))?;
    let bytes = dims.iter().try_fold(size, |acc, &d| acc.checked_mul(d));
    let shown = dims.iter().map(u64::to_string).collect::<Vec<_>>().join(", ");
    match bytes {
        Some(b) if b <= declared => {}
        _ => bail!(
            "invalid parameter `{name}` in {file}: its header declares shape ({shown}) of {size}-byte elements, more \
             than the {declared} bytes its entry holds (a corrupt archive)"
        ),
    }
    if let (Some(b), Some(available)) = (bytes, crate::execute::memory::available_memory())
        && u128::from(b) > available
    {
        bail!(
            "invalid parameter `{name}` in {file}: shape ({shown}) needs {b} bytes, more than the {available} bytes \
             of memory this machine has available"
        );
    }
    Ok(())
}

/// The array `name` of the archive (`None` when absent), of element type `T` (`dtype`, numpy's
/// name, for the error).
fn read<T: ndarray_npy::ReadableElement>(
    npz: &mut NpzReader<std::fs::File>,
    path: &Path,
    names: &[String],
    (name, dtype): (&str, &str),
    file: &str,
) -> Result<Option<ArrayD<T>>> {
    if !names.iter().any(|n| n == name || n == &format!("{name}.npy")) {
        return Ok(None);
    }
    check_size(path, name, file)?;
    npz.by_name::<ndarray::OwnedRepr<T>, IxDyn>(name)
        .map(Some)
        .map_err(|e| err!("invalid parameter `{name}` in {file}: {e} (it must be {dtype}; docs/csi.md)"))
}

/// Reads and checks the archive `path` (σ² per RE defaults to `noise_w`).
pub fn read_npz(path: &Path, noise_w: f64) -> Result<SenseInput> {
    let file = path.display().to_string();
    let f = std::fs::File::open(path).with_context(|| format!("reading {file}"))?;
    let mut npz = NpzReader::new(f).map_err(|e| err!("{file}: not a NumPy .npz archive: {e}"))?;
    let names = npz.names().map_err(|e| err!("{file}: {e}"))?;
    let Some(csi) = read::<Complex64>(&mut npz, path, &names, ("csi", "complex128"), &file)? else {
        bail!("{file}: needs an array `csi` (complex128, shape (reports, antennas, subcarriers, symbols))");
    };
    let csi = match csi.ndim() {
        3 => csi.insert_axis(ndarray::Axis(0)),
        4 => csi,
        n => bail!(
            "invalid parameter `csi` in {file}: shape {:?} ({n} dimensions): (reports, antennas, subcarriers, \
             symbols) or (antennas, subcarriers, symbols) is needed",
            csi.shape()
        ),
    };
    let shape = csi.shape().to_vec();
    let r = shape[0];
    let Some(ap) = read::<i64>(&mut npz, path, &names, ("ap", "int64"), &file)? else {
        bail!("{file}: needs an integer array `ap`, the AP of each of the {r} report(s)");
    };
    if ap.len() != r || ap.ndim() > 1 {
        bail!("invalid parameter `ap` in {file}: {} value(s) for {r} report(s)", ap.len());
    }
    let ap: Vec<usize> = ap
        .iter()
        .enumerate()
        .map(|(i, &a)| {
            usize::try_from(a)
                .map_err(|_| err!("invalid parameter `ap[{i}]` = {a} in {file}: an AP index >= 0"))
        })
        .collect::<Result<_>>()?;
    let rbs = match read::<i64>(&mut npz, path, &names, ("rbs", "int64"), &file)? {
        None => 1,
        Some(a) if a.len() == 1 => {
            let v = a.iter().next().copied().unwrap_or(0);
            u32::try_from(v)
                .ok()
                .filter(|&v| v >= 1)
                .ok_or_else(|| err!("invalid parameter `rbs` = {v} in {file}: a count >= 1"))?
        }
        Some(a) => {
            bail!("invalid parameter `rbs` in {file}: one integer for every report, got {} values", a.len())
        }
    };
    let per_report = |a: Option<ArrayD<f64>>, name: &str, default: f64| -> Result<Vec<f64>> {
        match a {
            None => Ok(vec![default; r]),
            Some(a) if a.len() == 1 => Ok(vec![a.iter().next().copied().unwrap_or(default); r]),
            Some(a) if a.len() == r && a.ndim() == 1 => Ok(a.iter().copied().collect()),
            Some(a) => bail!("invalid parameter `{name}` in {file}: {} value(s) for {r} report(s)", a.len()),
        }
    };
    let noise =
        per_report(read::<f64>(&mut npz, path, &names, ("noise_w", "float64"), &file)?, "noise_w", noise_w)?;
    let axis_rad =
        per_report(read::<f64>(&mut npz, path, &names, ("axis_rad", "float64"), &file)?, "axis_rad", 0.0)?;
    let aps = match read::<f64>(&mut npz, path, &names, ("aps", "float64"), &file)? {
        None => None,
        Some(a) if a.ndim() == 2 && a.shape()[1] == 2 => {
            Some(a.rows().into_iter().map(|row| Point::new(row[0], row[1])).collect::<Vec<_>>())
        }
        Some(a) => {
            bail!("invalid parameter `aps` in {file}: shape {:?}: (N, 2) positions are needed, m", a.shape())
        }
    };
    let (m, n, l) = (shape[1], shape[2], shape[3]);
    let csi = (0..r)
        .map(|i| Csi {
            y: csi.index_axis(ndarray::Axis(0), i).iter().copied().collect(),
            antennas: m,
            subcarriers: n,
            symbols: u32::try_from(l).unwrap_or(u32::MAX),
            noise_w: noise[i],
        })
        .collect();
    Ok(SenseInput { csi, ap, rbs, axis_rad, aps })
}

/// Each report of `input` as the APs of `scenario` would send it. Errors name the report.
pub fn sense(input: &SenseInput, scenario: &Scenario) -> Result<Vec<RangeReport>> {
    scenario.validate_pilots(input.rbs).map_err(|e| err!("{e}"))?;
    if let Some(aps) = &input.aps
        && let Some((i, &a)) = input.ap.iter().enumerate().find(|&(_, &a)| a >= aps.len())
    {
        bail!("invalid parameter `ap[{i}]` = {a}: the archive's `aps` holds {} AP(s)", aps.len());
    }
    let sensor = Sensor::new(scenario);
    let mut scratch = EchoScratch::default();
    input
        .csi
        .iter()
        .zip(&input.ap)
        .zip(&input.axis_rad)
        .enumerate()
        .map(|(i, ((c, &ap), &axis))| {
            sensor.sense_csi(ap, c, input.rbs, axis, &mut scratch).map_err(|e| err!("report {i}: {e}"))
        })
        .collect()
}

/// The reports as `isac localize`'s JSON input: the APs, each report's range and the variance
/// the edge server weighs it by (the scenario's ranging: RSS, ToA or their fusion, projected to
/// the plane in a hall), and the scenario's overrides but for the sensing's (`sensing.*`,
/// `estimator.weights`), which the ranges already carry.
pub fn localize_json(
    reports: &[RangeReport],
    aps: &[Point],
    scenario: &Scenario,
    overrides: &toml::Table,
) -> Result<serde_json::Value> {
    let weights = WeightModel::new(scenario).map_err(|e| err!("{e}"))?;
    let rows = reports
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let (range_m, variance_m2) = weights.report_range(r).map_err(|e| err!("report {i}: {e}"))?;
            Ok(serde_json::json!({"ap": r.ap, "range_m": range_m, "samples": r.samples, "variance_m2": variance_m2}))
        })
        .collect::<Result<Vec<_>>>()?;
    let aps: Vec<_> = aps.iter().map(|p| serde_json::json!({"x": p.x, "y": p.y})).collect();
    // the ranges carry the ranging (its range and variance, as the edge server weighs them):
    // localize fuses them in the plane with the paper's weights, so the sensing's overrides stay here
    let mut kept = overrides.clone();
    kept.remove("sensing");
    if let Some(toml::Value::Table(e)) = kept.get_mut("estimator") {
        e.remove("weights");
    }
    let scenario = serde_json::to_value(&kept).map_err(|e| err!("the scenario as JSON: {e}"))?;
    Ok(serde_json::json!({"aps": aps, "reports": rows, "scenario": scenario}))
}

/// `isac sense FILE.npz`: the archive's reports under the scenario of `scenario_file` (a TOML
/// table of overrides, as an experiment's `[scenario]`; the paper's without one), as JSON:
/// `isac localize`'s input when the archive gives `aps` (or always with `full = false`, which
/// then needs them), else, or with `full`, every field of every report.
pub fn run(path: &Path, scenario_file: Option<&Path>, full: bool) -> Result<String> {
    let overrides: toml::Table = match scenario_file {
        None => toml::Table::new(),
        Some(f) => {
            let text = std::fs::read_to_string(f).map_err(|e| {
                err!("invalid parameter `--scenario` = {}: cannot read the file: {e}", f.display())
            })?;
            toml::from_str(&text)
                .map_err(|e| err!("invalid parameter `--scenario` = {}: not TOML: {e}", f.display()))?
        }
    };
    let scenario = crate::experiment::scenario_from(&overrides)?;
    let input = read_npz(path, scenario.radio.link_budget().noise_w)?;
    let reports = sense(&input, &scenario).with_context(|| format!("in {}", path.display()))?;
    let value = match (&input.aps, full) {
        (Some(aps), false) => localize_json(&reports, aps, &scenario, &overrides)?,
        (None, false) => bail!(
            "{}: `isac localize` needs the AP positions: add an array `aps` (shape (N, 2), m) to the archive, or \
             pass --full for the reports alone",
            path.display()
        ),
        (_, true) => serde_json::to_value(&reports).map_err(|e| err!("the reports as JSON: {e}"))?,
    };
    serde_json::to_string_pretty(&value).map_err(|e| err!("the reports as JSON: {e}"))
}
