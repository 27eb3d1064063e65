//! Raw per-trial results on disk: shard outputs (`isac run --shard I/N`, combined by
//! `isac merge`) and the checkpoints that make an interrupted run resumable.
//!
//! A part file (format version 4) is one JSON header line (what was run: the format, the
//! experiment's source text, its configuration hash, seed, trials, shard), the postcard
//! encoding of the raw per-trial results of some of its point groups, and a 48-byte end
//! marker: `ISACEND\x06`, the number of bytes before the marker (u64, little-endian) and their
//! SHA-256. [`read`] verifies all of it before it decodes anything, so a file that was cut
//! short, extended, corrupted or written by another format version is refused with what is
//! wrong, never merged or resumed. Merging concatenates trial ranges in order, so merged
//! statistics are bit-identical to those of an unsharded run.

use crate::experiment::Experiment;
use crate::output::write_atomic_with;
use crate::{Context, Kind, Result, bail, err};
use isac::montecarlo::PointResult;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::io::Write;
use std::ops::Range;
use std::path::Path;

/// Format tag of the header: the part-file format and its version.
const FORMAT: &str = "isac-part-6";

/// The prefix of every version's format tag.
const FORMAT_PREFIX: &str = "isac-part-";

/// First bytes of the end marker (the last byte is the format version).
const END_MAGIC: &[u8; 8] = b"ISACEND\x06";

/// Bytes of the end marker: magic, length, SHA-256.
const END_LEN: usize = 8 + 8 + 32;

/// What a part file holds.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    /// `FORMAT`.
    pub format: String,
    /// Crate version that wrote it.
    pub version: String,
    /// Experiment name.
    pub experiment: String,
    /// Hash of the resolved configuration (every point's scenario, the methods, the options).
    pub config_hash: String,
    /// The experiment file's text (so `merge` can rebuild the outputs).
    pub source: String,
    /// Plots to produce (all of the experiment's when absent).
    pub plots: Option<Vec<String>>,
    /// Master seed.
    pub seed: u64,
    /// Trials per point of the whole run.
    pub trials: u64,
    /// This shard's index (0-based) and the number of shards.
    pub shard: u64,
    /// Number of shards.
    pub shards: u64,
    /// The trials this part covers.
    pub trial_range: Range<u64>,
    /// Indices of the point groups in the body, in order.
    pub groups: Vec<usize>,
}

/// 64-bit FNV-1a of `bytes`, as hex.
fn fnv1a(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= *b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Hash of everything that determines an experiment's per-trial results (seed and trials
/// are checked separately).
pub fn config_hash(exp: &Experiment) -> String {
    let m = &exp.file.experiment;
    let canonical = serde_json::json!({
        "name": m.name,
        "independent_points": m.independent_points,
        "sum_rate": m.sum_rate,
        "peb": m.peb,
        "exact_trials": m.exact_trials,
        "sketch_accuracy": m.sketch_accuracy,
        "methods": exp.methods,
        "points": exp.points.iter().map(|p| &p.scenario).collect::<Vec<_>>(),
    });
    fnv1a(canonical.to_string().as_bytes())
}

/// Trials of shard `i` of `n` out of `trials`: contiguous, balanced, covering 0..trials.
pub fn shard_range(trials: u64, i: u64, n: u64) -> Range<u64> {
    let at = |k: u64| ((trials as u128 * k as u128) / n as u128) as u64;
    at(i)..at(i + 1)
}

/// A writer that hashes and counts the bytes it passes on.
struct Hashing<W> {
    inner: W,
    hasher: Sha256,
    bytes: u64,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hasher.update(&buf[..n]);
        self.bytes += n as u64;
        Ok(n)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Writes a part file atomically, streaming the results so that they are not copied in memory
/// (the checksum is computed on the way); returns the SHA-256 of its content (hex).
pub fn write(path: &Path, header: &Header, results: &[PointResult]) -> Result<String> {
    let mut checksum = String::new();
    write_atomic_with(path, |tmp| {
        let file = std::io::BufWriter::new(std::fs::File::create(tmp)?);
        let mut out = Hashing { inner: file, hasher: Sha256::new(), bytes: 0 };
        serde_json::to_writer(&mut out, header)?;
        out.write_all(b"\n")?;
        let Hashing { mut inner, hasher, bytes } =
            postcard::to_io(results, out).context("encoding the results")?;
        let digest = hasher.finalize();
        inner.write_all(END_MAGIC)?;
        inner.write_all(&bytes.to_le_bytes())?;
        inner.write_all(&digest)?;
        inner.flush()?;
        checksum = hex(&digest);
        Ok(())
    })?;
    Ok(checksum)
}

/// Lower-case hexadecimal of `bytes`.
fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A part file, verified and decoded.
#[derive(Debug, Clone)]
pub struct Part {
    /// What was run.
    pub header: Header,
    /// The results of the groups `header.groups`, in order.
    pub results: Vec<PointResult>,
    /// SHA-256 of the file's content before its end marker (hex).
    pub sha256: String,
}

/// Reads and verifies a part file: its end marker, length and checksum first (so that no
/// byte of a corrupt file is interpreted), then its format version and header, then the
/// results. Every error names the file and says what is wrong.
pub fn read(path: &Path) -> Result<Part> {
    let name = path.display();
    let bytes = std::fs::read(path)
        .with_context(|| format!("reading {name}"))
        .map_err(|e| e.with_kind(Kind::Incompatible))?;
    from_bytes(&bytes, &name.to_string())
}

/// [`read`] of the bytes of a part file (`name` names it in errors).
pub fn from_bytes(bytes: &[u8], name: &str) -> Result<Part> {
    let len = bytes.len();
    let marked = len >= END_LEN && &bytes[len - END_LEN..len - END_LEN + 8] == END_MAGIC;
    if !marked {
        // a file of another version has no such marker; one of this version was cut short
        if let Some(v) = format_version(bytes).filter(|v| *v != FORMAT) {
            bail!(Kind::Incompatible, "{name}: {}", unsupported(v));
        }
        if !bytes.is_empty() && format_version(bytes).is_none() && !bytes.starts_with(b"{") {
            bail!(Kind::Incompatible, "{name}: not an isac part file (no JSON header line, no end marker)");
        }
        bail!(Kind::Incompatible, "{name}: truncated at byte {len} (its checksummed end marker is missing)");
    }
    let body = len - END_LEN;
    let recorded = u64::from_le_bytes(bytes[body + 8..body + 16].try_into().unwrap_or_default());
    if recorded != body as u64 {
        bail!(
            Kind::Incompatible,
            "{name}: truncated or extended: its end marker covers {recorded} bytes, the file holds {body}"
        );
    }
    let digest = Sha256::digest(&bytes[..body]);
    if digest[..] != bytes[body + 16..] {
        bail!(
            "{name}: checksum mismatch: the SHA-256 of its content is {}, its end marker says {} (the file is corrupt)",
            hex(&digest),
            hex(&bytes[body + 16..])
        );
    }
    // verified: interpret it
    let Some(split) = bytes[..body].iter().position(|&b| b == b'\n') else {
        bail!(Kind::Incompatible, "{name}: not an isac part file (no header line)");
    };
    let format = format_version(bytes).unwrap_or_default();
    if format != FORMAT {
        bail!(Kind::Incompatible, "{name}: {}", unsupported(format));
    }
    let header: Header = serde_json::from_slice(&bytes[..split])
        .map_err(|e| err!(Kind::Incompatible, "{name}: the header is not a version 4 header: {e}"))?;
    let results: Vec<PointResult> = postcard::from_bytes(&bytes[split + 1..body]).map_err(|e| {
        err!(Kind::Incompatible, "{name}: the results do not decode (written by another isac version?): {e}")
    })?;
    if results.len() != header.groups.len() {
        bail!(Kind::Incompatible, "{name}: {} results for {} groups", results.len(), header.groups.len());
    }
    let part = Part { header, results, sha256: hex(&digest) };
    part.check_payload().map_err(|e| e.context(name))?;
    Ok(part)
}

impl Part {
    /// Checks the header against itself and against the payload: the shard is one of the
    /// shards, the trial range is that shard's, the groups are distinct and ascending, and
    /// every result holds exactly the trials the header claims (a checksum proves only that
    /// the file is as written, not that what it claims is true: a part re-signed after an edit
    /// passes it). Errors name the field.
    pub fn check_payload(&self) -> Result<()> {
        let h = &self.header;
        if h.shards == 0 || h.shard >= h.shards {
            bail!(
                Kind::Incompatible,
                "field `shard` = {} of `shards` = {}: need 0 <= shard < shards",
                h.shard,
                h.shards
            );
        }
        if h.trials == 0 {
            bail!(Kind::Incompatible, "field `trials` = 0: a part covers at least one trial");
        }
        let expected = shard_range(h.trials, h.shard, h.shards);
        if h.trial_range != expected {
            bail!(
                Kind::Incompatible,
                "field `trial_range` = {:?}: shard {} of {} of {} trials covers {expected:?}",
                h.trial_range,
                h.shard,
                h.shards,
                h.trials
            );
        }
        if h.groups.windows(2).any(|w| w[0] >= w[1]) {
            bail!(Kind::Incompatible, "field `groups` = {:?}: must be distinct and ascending", h.groups);
        }
        for (g, r) in h.groups.iter().zip(&self.results) {
            if r.trials != h.trial_range {
                bail!(
                    Kind::Incompatible,
                    "field `trial_range` = {:?}: the payload of group {g} holds trials {:?}",
                    h.trial_range,
                    r.trials
                );
            }
            r.check_consistent()
                .map_err(|e| err!(Kind::Incompatible, "the payload of group {g} is inconsistent: {e}"))?;
        }
        Ok(())
    }
}

/// Checks, at a merge, that a part holds every group of its experiment and that each result
/// is its group's (the same budgets and methods). Errors name the file and the field.
pub fn check_against_groups(part: &Part, groups: &[crate::runner::Group], path: &Path) -> Result<()> {
    let h = &part.header;
    if h.groups != (0..groups.len()).collect::<Vec<_>>() {
        bail!(
            Kind::Incompatible,
            "{}: field `groups` = {:?}: shard {} of `{}` is incomplete (the experiment has {} groups)",
            path.display(),
            h.groups,
            h.shard,
            h.experiment,
            groups.len()
        );
    }
    for (k, (g, r)) in groups.iter().zip(&part.results).enumerate() {
        let labels: Vec<&str> = g.spec.methods.iter().map(|m| m.label.as_str()).collect();
        if r.methods != labels {
            bail!(
                Kind::Incompatible,
                "{}: the payload of group {k} holds methods {:?}, the experiment's are {labels:?}",
                path.display(),
                r.methods
            );
        }
        // a group's results hold its budgets in its own order (computed or restricted to it)
        if r.j_values != g.spec.j_values {
            bail!(
                Kind::Incompatible,
                "{}: the payload of group {k} holds budgets {:?}, the experiment's group has {:?}",
                path.display(),
                r.j_values,
                g.spec.j_values
            );
        }
        // a track keeps its judged epochs per trial (docs/tracking.md)
        let s = &g.spec.scenario;
        let per = if s.is_track() { u64::from(s.track.scored()) } else { 1 };
        if r.values_per_trial != per {
            bail!(
                Kind::Incompatible,
                "{}: the payload of group {k} holds {} values per trial, the experiment's group {per}",
                path.display(),
                r.values_per_trial
            );
        }
    }
    Ok(())
}

/// The `format` of the JSON header line at the start of `bytes`, if it has one.
fn format_version(bytes: &[u8]) -> Option<&str> {
    let line = &bytes[..bytes.iter().position(|&b| b == b'\n')?];
    // the first field of a header is its format; take it without trusting the rest
    let text = std::str::from_utf8(line.get(..line.len().min(64))?).ok()?;
    let rest = text.strip_prefix("{\"format\":\"")?;
    rest.split('"').next()
}

/// The message for a file of format `format`.
fn unsupported(format: &str) -> String {
    match format.strip_prefix(FORMAT_PREFIX) {
        Some(v) => format!(
            "part-file format version {v} unsupported (this isac reads version {}): compute the shard again with this version",
            &FORMAT[FORMAT_PREFIX.len()..]
        ),
        None => format!("not an isac part file (format `{format}`)"),
    }
}

impl Header {
    /// A header for `exp` and the given run.
    pub fn new(
        exp: &Experiment,
        plots: Option<Vec<String>>,
        seed: u64,
        trials: u64,
        shard: (u64, u64),
    ) -> Header {
        Header {
            format: FORMAT.into(),
            version: env!("CARGO_PKG_VERSION").into(),
            experiment: exp.name().into(),
            config_hash: config_hash(exp),
            source: exp.source.clone(),
            plots,
            seed,
            trials,
            shard: shard.0,
            shards: shard.1,
            trial_range: shard_range(trials, shard.0, shard.1),
            groups: Vec::new(),
        }
    }

    /// Whether `other` comes from the same configuration, seed, trials and sharding.
    pub fn compatible(&self, other: &Header) -> std::result::Result<(), String> {
        let differs = |what: &str, a: &dyn std::fmt::Display, b: &dyn std::fmt::Display| {
            Err(format!("{what} differs: {a} vs {b}"))
        };
        if self.experiment != other.experiment {
            return differs("the experiment", &self.experiment, &other.experiment);
        }
        // another version may sample other values from the same configuration
        if self.version != other.version {
            return differs("the isac version that computed it", &self.version, &other.version);
        }
        if self.config_hash != other.config_hash {
            return differs("the configuration (hash)", &self.config_hash, &other.config_hash);
        }
        if self.seed != other.seed {
            return differs("the seed", &self.seed, &other.seed);
        }
        if self.trials != other.trials {
            return differs("the trial count", &self.trials, &other.trials);
        }
        if self.shards != other.shards {
            return differs("the number of shards", &self.shards, &other.shards);
        }
        if self.plots != other.plots {
            return Err("the requested plots differ".into());
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_trials() {
        for (trials, n) in [(10u64, 3u64), (100_000, 7), (5, 5), (2, 3)] {
            let mut next = 0;
            for i in 0..n {
                let r = shard_range(trials, i, n);
                assert_eq!(r.start, next);
                next = r.end;
            }
            assert_eq!(next, trials);
        }
    }

    fn tiny_part(dir: &Path) -> (std::path::PathBuf, Header) {
        let exp = Experiment::parse("[experiment]\nname = \"t\"\ntrials = 4\n", "test").unwrap();
        let mut header = Header::new(&exp, None, 1, 4, (0, 1));
        header.groups = vec![0];
        let spec =
            isac::montecarlo::PointSpec::new(exp.points[0].scenario.clone(), exp.points[0].methods.clone());
        let r = isac::montecarlo::run_point(&spec, &isac::montecarlo::RunConfig::new(1, 0, 0..4), &|_| {})
            .unwrap();
        let path = dir.join("t.part-0-of-1");
        write(&path, &header, &[r]).unwrap();
        (path, header)
    }

    fn error(path: &Path) -> String {
        format!("{:#}", read(path).unwrap_err())
    }

    #[test]
    fn a_part_file_is_verified_before_it_is_trusted() {
        let dir = std::env::temp_dir().join(format!("isac-parts-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (path, header) = tiny_part(&dir);
        let good = std::fs::read(&path).unwrap();
        let part = read(&path).unwrap();
        assert_eq!(part.header, header);
        assert_eq!(part.sha256.len(), 64);
        // one byte flipped in the middle of the payload
        let mut bad = good.clone();
        let mid = bad.len() / 2 + 20;
        bad[mid] ^= 0x40;
        std::fs::write(&path, &bad).unwrap();
        assert!(error(&path).contains("checksum mismatch"), "{}", error(&path));
        // truncated
        std::fs::write(&path, &good[..good.len() - 100]).unwrap();
        let e = error(&path);
        assert!(e.contains(&format!("truncated at byte {}", good.len() - 100)), "{e}");
        // extended
        let mut longer = good.clone();
        longer.extend_from_slice(b"junk");
        std::fs::write(&path, &longer).unwrap();
        assert!(error(&path).contains("truncated at byte"), "{}", error(&path));
        // another format version
        let text = String::from_utf8_lossy(&good).replacen("isac-part-6", "isac-part-5", 1).into_bytes();
        std::fs::write(&path, &text).unwrap();
        assert!(error(&path).contains("format version 5 unsupported"), "{}", error(&path));
        // not a part file at all
        std::fs::write(&path, b"hello\nworld").unwrap();
        assert!(error(&path).contains("not an isac part file"), "{}", error(&path));
        std::fs::write(&path, b"").unwrap();
        assert!(error(&path).contains("truncated at byte 0"), "{}", error(&path));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
