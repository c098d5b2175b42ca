//! Evidence: every sighting recorded with its frame, time, range, zone
//! verdict, a snapshot and the frame's metadata, written by a thread of its
//! own so that the processing loop never waits on the disk; and exported as
//! an HTML report with the pictures.
//!
//! Folder layout: `index.jsonl` (one [`EvidenceEntry`] per line, in
//! sequence order), `img/c<camera>_f<frame>_s<seq>.jpg`, `report.html`.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{SystemTime, UNIX_EPOCH};

use rhvm_core::RgbImage;
use serde::{Deserialize, Serialize};

use crate::record::FrameRecord;
use crate::video::jpeg_into;
use crate::{Result, StationError};

/// One evidence record.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvidenceEntry {
    /// Sequence number, 0, 1, 2, … with no gaps.
    pub seq: u64,
    /// Camera index.
    pub camera: u16,
    /// Camera name (its specification).
    pub camera_name: String,
    /// Frame index.
    pub frame: u64,
    /// Frame time, s.
    pub t: f64,
    /// Wall-clock time of the record, ms since the Unix epoch.
    pub unix_ms: u64,
    /// Why it was recorded: `new`, `entered-zone`, `left-zone`, `periodic`,
    /// `snapshot`, `recording`.
    pub reason: String,
    /// The sighting's track, if it is a sighting.
    pub track: Option<u32>,
    /// Its class.
    pub kind: Option<String>,
    /// Its range, m.
    pub range_m: Option<f64>,
    /// Whether it was inside the zone.
    pub inside_zone: bool,
    /// The snapshot, relative to the evidence folder.
    pub image: String,
    /// The frame's full metadata.
    pub metadata: FrameRecord,
}

/// A sighting to record, as decided by [`SightingPolicy`].
#[derive(Debug, Clone, PartialEq)]
pub struct Sighting {
    /// Track.
    pub track: u32,
    /// Reason (`new`, `entered-zone`, `left-zone`, `periodic`).
    pub reason: &'static str,
}

/// Which detections become evidence: a track when first seen, whenever it
/// enters or leaves the zone, and every `interval_s` while it stays in view.
#[derive(Debug, Clone)]
pub struct SightingPolicy {
    interval_s: f64,
    last: HashMap<u32, (f64, bool)>,
}

impl SightingPolicy {
    /// A policy re-recording visible tracks every `interval_s` seconds.
    ///
    /// # Errors
    /// [`StationError::InvalidParameter`] unless `interval_s` > 0.
    pub fn new(interval_s: f64) -> Result<Self> {
        if !(interval_s.is_finite() && interval_s > 0.0) {
            return Err(StationError::InvalidParameter {
                name: "evidence_interval_s",
                reason: format!("must be > 0, got {interval_s}"),
            });
        }
        Ok(Self { interval_s, last: HashMap::new() })
    }

    /// The sightings in one camera's frame.
    pub fn sightings(&mut self, rec: &FrameRecord) -> Vec<Sighting> {
        let mut out = Vec::new();
        for d in &rec.detections {
            let reason = match self.last.get(&d.track) {
                None => Some("new"),
                Some(&(_, inside)) if inside != d.inside_zone => {
                    Some(if d.inside_zone { "entered-zone" } else { "left-zone" })
                }
                // Time going backwards (a looping clip) restarts the clock.
                Some(&(t, _)) if rec.t - t >= self.interval_s || rec.t < t => Some("periodic"),
                Some(_) => None,
            };
            if let Some(reason) = reason {
                self.last.insert(d.track, (rec.t, d.inside_zone));
                out.push(Sighting { track: d.track, reason });
            }
        }
        out
    }
}

/// Resolves `rel` inside `dir`, refusing anything that could leave it:
/// empty or absolute paths, `..`, `.`, backslashes, characters outside
/// `[A-Za-z0-9._-]` and `/`, and symbolic links that point out.
///
/// # Errors
/// [`StationError::PathEscape`].
pub fn resolve_inside(dir: &Path, rel: &str) -> Result<PathBuf> {
    let esc = || StationError::PathEscape(rel.to_string());
    if rel.is_empty()
        || rel.len() > 200
        || !rel.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-/".contains(&b))
        || rel.starts_with('/')
    {
        return Err(esc());
    }
    let p = Path::new(rel);
    if !p.components().all(|c| matches!(c, Component::Normal(s) if s != ".." && s != ".")) {
        return Err(esc());
    }
    let base = dir.canonicalize().map_err(|_| esc())?;
    let full = base.join(p).canonicalize().map_err(|_| esc())?;
    if full.starts_with(&base) && full != base { Ok(full) } else { Err(esc()) }
}

struct Job {
    entry: EvidenceEntry,
    image: RgbImage,
}

/// The evidence writer: a thread, a queue and the counters that show no
/// record was lost.
#[derive(Debug)]
pub struct EvidenceRecorder {
    dir: PathBuf,
    tx: Mutex<Option<mpsc::Sender<Job>>>,
    next_seq: AtomicU64,
    stats: Arc<EvidenceStats>,
    thread: Mutex<Option<JoinHandle<()>>>,
}

/// Counters of an [`EvidenceRecorder`].
#[derive(Debug, Default)]
pub struct EvidenceStats {
    /// Records handed to the writer.
    pub submitted: AtomicU64,
    /// Records on disk (image and index line).
    pub written: AtomicU64,
    /// Records that failed to write.
    pub failed: AtomicU64,
}

fn unix_ms() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

impl EvidenceRecorder {
    /// Opens (creating) the evidence folder `dir`; sequence numbers carry
    /// on after the records already in its index.
    ///
    /// # Errors
    /// [`StationError::Io`] when the folder cannot be created or its index
    /// read.
    pub fn open(dir: impl AsRef<Path>) -> Result<Self> {
        let dir = dir.as_ref().to_path_buf();
        fs::create_dir_all(dir.join("img")).map_err(|e| StationError::io(format!("create {}", dir.display()), &e))?;
        let existing = read_index(&dir)?.len() as u64;
        let stats = Arc::new(EvidenceStats::default());
        let (tx, rx) = mpsc::channel::<Job>();
        let (d2, s2) = (dir.clone(), stats.clone());
        let thread = std::thread::Builder::new()
            .name("evidence".into())
            .spawn(move || writer(&d2, &rx, &s2))
            .map_err(|e| StationError::io("spawn the evidence writer", &e))?;
        Ok(Self {
            dir,
            tx: Mutex::new(Some(tx)),
            next_seq: AtomicU64::new(existing),
            stats,
            thread: Mutex::new(Some(thread)),
        })
    }

    /// The evidence folder.
    #[must_use]
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The counters.
    #[must_use]
    pub fn stats(&self) -> &Arc<EvidenceStats> {
        &self.stats
    }

    /// Queues one record (never blocks); returns its sequence number.
    pub fn submit(
        &self,
        camera_name: &str,
        rec: &FrameRecord,
        image: &RgbImage,
        reason: &str,
        track: Option<u32>,
    ) -> u64 {
        let seq = self.next_seq.fetch_add(1, Ordering::SeqCst);
        let det = track.and_then(|tr| rec.detections.iter().find(|d| d.track == tr));
        let entry = EvidenceEntry {
            seq,
            camera: rec.camera,
            camera_name: camera_name.to_string(),
            frame: rec.frame,
            t: rec.t,
            unix_ms: unix_ms(),
            reason: reason.to_string(),
            track,
            kind: det.map(|d| d.kind.clone()),
            range_m: det.and_then(|d| d.range_m),
            inside_zone: det.is_some_and(|d| d.inside_zone),
            image: format!("img/c{}_f{}_s{seq}.jpg", rec.camera, rec.frame),
            metadata: rec.clone(),
        };
        self.stats.submitted.fetch_add(1, Ordering::SeqCst);
        let sent = match self.tx.lock() {
            Ok(g) => g.as_ref().is_some_and(|tx| tx.send(Job { entry, image: image.clone() }).is_ok()),
            Err(_) => false,
        };
        if !sent {
            self.stats.failed.fetch_add(1, Ordering::SeqCst);
        }
        seq
    }

    /// Waits until every queued record is on disk, then stops the writer.
    pub fn finish(&self) {
        if let Ok(mut g) = self.tx.lock() {
            *g = None;
        }
        let t = self.thread.lock().ok().and_then(|mut g| g.take());
        if let Some(t) = t {
            let _ = t.join();
        }
    }
}

impl Drop for EvidenceRecorder {
    fn drop(&mut self) {
        self.finish();
    }
}

fn writer(dir: &Path, rx: &mpsc::Receiver<Job>, stats: &EvidenceStats) {
    let index = dir.join("index.jsonl");
    let mut jpeg = Vec::new();
    while let Ok(job) = rx.recv() {
        let ok = (|| -> std::io::Result<()> {
            jpeg_into(&job.image, 90, &mut jpeg).map_err(std::io::Error::other)?;
            fs::write(dir.join(&job.entry.image), &jpeg)?;
            let mut line = serde_json::to_string(&job.entry).map_err(std::io::Error::other)?;
            line.push('\n');
            let mut f = fs::OpenOptions::new().create(true).append(true).open(&index)?;
            f.write_all(line.as_bytes())?;
            f.flush()
        })();
        match ok {
            Ok(()) => stats.written.fetch_add(1, Ordering::SeqCst),
            Err(_) => stats.failed.fetch_add(1, Ordering::SeqCst),
        };
    }
}

/// Reads the evidence index of `dir` (empty when there is none yet).
///
/// # Errors
/// [`StationError::Io`] for an unreadable index, [`StationError::InvalidParameter`]
/// for a malformed line (with its number).
pub fn read_index(dir: &Path) -> Result<Vec<EvidenceEntry>> {
    let path = dir.join("index.jsonl");
    let f = match fs::File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(StationError::io(format!("open {}", path.display()), &e)),
    };
    let mut out = Vec::new();
    for (i, line) in BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|e| StationError::io(format!("read {}", path.display()), &e))?;
        if line.trim().is_empty() {
            continue;
        }
        let e: EvidenceEntry = serde_json::from_str(&line).map_err(|e| StationError::InvalidParameter {
            name: "index.jsonl",
            reason: format!("line {}: {e}", i + 1),
        })?;
        out.push(e);
    }
    Ok(out)
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// The evidence report as HTML: a table of every record with its picture
/// (paths relative to the evidence folder, so the folder is self-contained).
#[must_use]
pub fn report_html(entries: &[EvidenceEntry]) -> String {
    let mut s = String::from(
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>RHVM evidence report</title><style>\
         body{font-family:sans-serif;margin:1em}table{border-collapse:collapse}td,th{border:1px solid #999;\
         padding:4px;vertical-align:top}tr.in{background:#fdd}img{width:320px}</style></head><body>\
         <h1>RHVM evidence report</h1>",
    );
    let inside = entries.iter().filter(|e| e.inside_zone).count();
    let _ = write!(
        s,
        "<p>{} records, {inside} inside the mitigation zone.</p><table><tr><th>#</th><th>camera</th><th>frame</th>\
         <th>t (s)</th><th>time (UTC ms)</th><th>reason</th><th>track</th><th>kind</th><th>range (m)</th>\
         <th>zone</th><th>zone radius (m)</th><th>snapshot</th></tr>",
        entries.len()
    );
    for e in entries {
        let _ = write!(
            s,
            "<tr class=\"{}\"><td>{}</td><td>{} {}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{:.0}</td><td><a href=\"{img}\"><img src=\"{img}\" alt=\"frame {}\"></a></td></tr>",
            if e.inside_zone { "in" } else { "out" },
            e.seq,
            e.camera,
            esc(&e.camera_name),
            e.frame,
            e.t,
            e.unix_ms,
            esc(&e.reason),
            e.track.map_or(String::new(), |t| t.to_string()),
            esc(e.kind.as_deref().unwrap_or("")),
            e.range_m.map_or(String::new(), |r| format!("{r:.0}")),
            if e.inside_zone { "INSIDE" } else { "outside" },
            e.metadata.zone_radius_m,
            e.frame,
            img = esc(&e.image),
        );
    }
    s.push_str("</table></body></html>\n");
    s
}

/// Writes `report.html` into the evidence folder from its index; returns
/// its path.
///
/// # Errors
/// As [`read_index`], and [`StationError::Io`] when it cannot be written.
pub fn export_report(dir: &Path) -> Result<PathBuf> {
    let entries = read_index(dir)?;
    let path = dir.join("report.html");
    fs::write(&path, report_html(&entries)).map_err(|e| StationError::io(format!("write {}", path.display()), &e))?;
    Ok(path)
}
