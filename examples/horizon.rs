//! Horizon detection and tracking on footage (an image directory, a Y4M or
//! an MP4/H.264 video, all read through rhvm-sensors' `FrameSource`) or a
//! simulated clip, with an optional ground-truth summary.
//!
//! ```text
//! cargo run --release --example horizon -- INPUT [--independent] [--method wavelet|hough]
//!     [--radius 7] [--csv OUT.csv] [--gt FILE] [--fps 25]
//! ```
//!
//! `INPUT` is a directory of images (PNG/JPEG/TIFF, 8 or 16 bit, natural
//! file-name order), a `.y4m` or `.mp4` file, or `sim:<preset>[:frames]`
//! (default 300 frames). The CSV has the header
//! `frame,time_s,y_left,y_right,confidence,status,ms`; failed frames keep
//! their row with empty y values, and unreadable frames get the status
//! `Unreadable` (they are reported and skipped, the run goes on). `--gt` takes a CSV
//! `image,width,height,y_left,y_right` or a simulator `gt.jsonl`; a
//! simulated input carries its own truth.

use std::collections::HashMap;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::{Parser, ValueEnum};
use rhvm::core::{GrayImage, Horizon, RgbImage};
use rhvm::horizon::eval::EvalAccumulator;
use rhvm::horizon::{
    DetectionStatus, DetectorConfig, FrameRef, HorizonDetector, HorizonTracker, HoughConfig, HoughDetector, Preprocess,
    TrackStatus, TrackerConfig,
};
use rhvm::sensors::{
    CameraId, FrameData, FrameSource, FrameTiming, ImageDirOptions, ImageDirSource, Mp4Source, Y4mReader,
};
use rhvm::sim::{Preset, Simulator};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    Wavelet,
    Hough,
}

#[derive(Debug, Parser)]
#[command(about = "Detect and track the sea horizon (thesis chapter 5)")]
struct Args {
    /// A directory of images, a .y4m or .mp4 video, or sim:<preset>[:frames].
    input: String,
    /// Treat every image as an unrelated still (no tracking).
    #[arg(long)]
    independent: bool,
    /// Detector.
    #[arg(long, value_enum, default_value = "wavelet")]
    method: Method,
    /// Dark-channel disc radius, pixels (7 = the thesis's 15×15).
    #[arg(long, default_value_t = 7)]
    radius: u32,
    /// Write per-frame results here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Ground truth: CSV image,width,height,y_left,y_right or a simulator gt.jsonl.
    #[arg(long)]
    gt: Option<PathBuf>,
    /// Frame rate for directory input (time_s = index / fps; videos carry their own times).
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
}

enum Img {
    Rgb(RgbImage),
    Gray(GrayImage),
}

impl Img {
    fn as_frame(&self) -> FrameRef<'_> {
        match self {
            Img::Rgb(i) => FrameRef::Rgb(i),
            Img::Gray(i) => FrameRef::Gray(i),
        }
    }
    fn height(&self) -> u32 {
        self.as_frame().height()
    }
}

/// One input frame: its name for the CSV, time, pixels and truth (if known).
struct Item {
    name: String,
    index: usize,
    t: f64,
    img: Img,
    truth: Option<Option<Horizon>>,
}

type BoxError = Box<dyn std::error::Error>;

/// A frame the source could not deliver (reported, then skipped).
#[derive(Debug)]
struct Unreadable {
    name: String,
    index: usize,
    t: f64,
    error: String,
}

impl std::fmt::Display for Unreadable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "frame {} ({}): {}", self.index, self.name, self.error)
    }
}

impl std::error::Error for Unreadable {}

/// The detector's input from a sensors frame (16-bit grey keeps its high byte).
fn img_from_frame_data(d: FrameData) -> Img {
    match d {
        FrameData::Rgb8(c) => Img::Rgb(c),
        FrameData::Gray8(g) => Img::Gray(g),
        g @ FrameData::Gray16(_) => Img::Gray(g.to_gray8()),
    }
}

/// Opens footage through the sensors traits; with the frame names used to
/// match a ground-truth CSV (file names for a directory, indices otherwise).
fn open_footage(path: &Path, fps: f64) -> Result<(Box<dyn FrameSource>, Vec<String>), BoxError> {
    if !path.exists() {
        return Err(format!("input {} does not exist", path.display()).into());
    }
    if path.is_dir() {
        let opts = ImageDirOptions { timing: FrameTiming::Fps { fps, t0: 0.0 }, ..ImageDirOptions::default() };
        let src = ImageDirSource::open(path, opts)?;
        let names = src
            .files()
            .iter()
            .map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default())
            .collect();
        return Ok((Box::new(src), names));
    }
    let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("y4m") => Ok((Box::new(Y4mReader::open(path, CameraId(0))?), Vec::new())),
        Some("mp4") => Ok((Box::new(Mp4Source::open(path, CameraId(0))?), Vec::new())),
        _ => Err(format!("{}: not a directory, a .y4m or .mp4 video, or sim:<preset>", path.display()).into()),
    }
}

/// Ground truth keyed by file name (CSV) or by frame index (gt.jsonl).
#[derive(Default)]
struct Truth {
    by_name: HashMap<String, Option<Horizon>>,
    by_index: HashMap<usize, Option<Horizon>>,
}

fn read_truth(path: &Path) -> Result<Truth, BoxError> {
    let text = fs::read_to_string(path)?;
    let mut truth = Truth::default();
    let is_jsonl = path.extension().is_some_and(|e| e == "jsonl") || text.trim_start().starts_with('{');
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        if is_jsonl {
            let v: serde_json::Value =
                serde_json::from_str(line).map_err(|e| format!("{}:{}: {e}", path.display(), n + 1))?;
            let frame =
                v["frame"].as_u64().ok_or_else(|| format!("{}:{}: no frame index", path.display(), n + 1))? as usize;
            let width = v["camera"]["width"].as_u64().unwrap_or(0) as u32;
            let h = match (&v["horizon"]["y_left"], &v["horizon"]["y_right"]) {
                (serde_json::Value::Number(a), serde_json::Value::Number(b)) => {
                    Some(Horizon::new(a.as_f64().unwrap_or(f64::NAN), b.as_f64().unwrap_or(f64::NAN), width)?)
                }
                _ => None,
            };
            truth.by_index.insert(frame, h);
        } else {
            if n == 0 && line.starts_with("image") {
                continue;
            }
            let f: Vec<&str> = line.split(',').map(str::trim).collect();
            if f.len() != 5 {
                return Err(format!("{}:{}: expected image,width,height,y_left,y_right", path.display(), n + 1).into());
            }
            let width: u32 = f[1].parse().map_err(|e| format!("{}:{}: width: {e}", path.display(), n + 1))?;
            let h = if f[3].is_empty() || f[4].is_empty() {
                None
            } else {
                let yl: f64 = f[3].parse().map_err(|e| format!("{}:{}: y_left: {e}", path.display(), n + 1))?;
                let yr: f64 = f[4].parse().map_err(|e| format!("{}:{}: y_right: {e}", path.display(), n + 1))?;
                Some(Horizon::new(yl, yr, width)?)
            };
            truth.by_name.insert(f[0].to_string(), h);
        }
    }
    Ok(truth)
}

fn status_name(s: TrackStatus) -> &'static str {
    match s {
        TrackStatus::Detected => "Detected",
        TrackStatus::Tracked => "Tracked",
        TrackStatus::Predicted => "Predicted",
        TrackStatus::Lost => "Lost",
    }
}

fn main() -> Result<(), BoxError> {
    let args = Args::parse();
    let det_cfg =
        DetectorConfig { preprocess: Preprocess::DarkChannel { radius: args.radius }, ..DetectorConfig::default() };
    let mut detector = HorizonDetector::new(det_cfg)?;
    let mut tracker = HorizonTracker::new(TrackerConfig { detector: det_cfg, ..TrackerConfig::default() })?;
    let hough = HoughDetector::new(HoughConfig::default())?;
    let truth = args.gt.as_deref().map(read_truth).transpose()?;

    // Frames come one at a time (a simulated clip is rendered on demand).
    let mut frames: Box<dyn Iterator<Item = Result<Item, BoxError>>> =
        if let Some(spec) = args.input.strip_prefix("sim:") {
            let mut parts = spec.splitn(2, ':');
            let preset: Preset = parts.next().unwrap_or("clear").parse()?;
            let n: usize = parts.next().map(str::parse).transpose()?.unwrap_or(300);
            let mut sim = Simulator::preset(preset, 1)?;
            Box::new((0..n).map(move |i| {
                let (img, t) = sim.frame(i)?;
                Ok(Item { name: i.to_string(), index: i, t: t.t, img: Img::Rgb(img), truth: Some(t.horizon) })
            }))
        } else {
            let (mut src, names) = open_footage(Path::new(&args.input), args.fps)?;
            let fps = args.fps;
            let mut index = 0usize;
            let mut errors_in_a_row = 0usize;
            Box::new(std::iter::from_fn(move || {
                let i = index;
                index += 1;
                let name = names.get(i).cloned().unwrap_or_else(|| i.to_string());
                match src.next_frame() {
                    Ok(None) => None,
                    Ok(Some(f)) => {
                        errors_in_a_row = 0;
                        Some(Ok(Item { name, index: i, t: f.t, img: img_from_frame_data(f.data), truth: None }))
                    }
                    // A bad frame is reported and skipped; a stream that keeps failing ends the run.
                    Err(e) if errors_in_a_row < 100 && (i < names.len() || names.is_empty()) => {
                        errors_in_a_row += 1;
                        Some(Err(Unreadable { name, index: i, t: i as f64 / fps, error: e.to_string() }.into()))
                    }
                    Err(e) => Some(Err(format!("frame {i}: {e} (giving up)").into())),
                }
            }))
        };

    let mut csv = match &args.csv {
        Some(p) => Some(std::io::BufWriter::new(fs::File::create(p)?)),
        None => None,
    };
    if let Some(w) = csv.as_mut() {
        writeln!(w, "frame,time_s,y_left,y_right,confidence,status,ms")?;
    }
    let mut eval = EvalAccumulator::default();
    let mut any_truth = false;
    let mut unreadable = 0usize;
    for item in &mut frames {
        let item = match item {
            Ok(item) => item,
            Err(e) => match e.downcast::<Unreadable>() {
                Ok(u) => {
                    eprintln!("horizon: frame {} ({}): {}", u.index, u.name, u.error);
                    unreadable += 1;
                    if let Some(w) = csv.as_mut() {
                        writeln!(w, "{},{:.6},,,0.0000,Unreadable,0.000", u.name, u.t)?;
                    }
                    // A stream that stops after an error (a truncated video) ends here.
                    if !Path::new(&args.input).is_dir() {
                        break;
                    }
                    continue;
                }
                Err(e) => return Err(e),
            },
        };
        let frame = item.img.as_frame();
        let start = Instant::now();
        let (hz, conf, status) = match (args.method, args.independent) {
            (Method::Hough, _) => {
                let d = hough.detect(frame)?;
                (d.horizon, d.confidence, if d.status == DetectionStatus::Detected { "Detected" } else { "Failed" })
            }
            (Method::Wavelet, true) => {
                let d = detector.detect(frame)?;
                (d.horizon, d.confidence, if d.status == DetectionStatus::Detected { "Detected" } else { "Failed" })
            }
            (Method::Wavelet, false) => {
                let o = tracker.process(frame, item.t)?;
                (o.corrected, o.confidence, status_name(o.status))
            }
        };
        let ms = start.elapsed().as_secs_f64() * 1e3;
        if let Some(w) = csv.as_mut() {
            let (yl, yr) = hz
                .map_or((String::new(), String::new()), |h| (format!("{:.3}", h.y_left), format!("{:.3}", h.y_right)));
            writeln!(w, "{},{:.6},{yl},{yr},{conf:.4},{status},{ms:.3}", item.name, item.t)?;
        }
        let gt = match (&truth, item.truth) {
            (Some(tr), _) => tr.by_name.get(&item.name).or_else(|| tr.by_index.get(&item.index)).copied(),
            (None, own) => own,
        };
        if let Some(gt) = gt {
            any_truth = true;
            eval.add(hz.as_ref(), gt.as_ref(), item.img.height(), ms);
        }
    }
    if let Some(w) = csv.as_mut() {
        w.flush()?;
    }
    if unreadable > 0 {
        eprintln!("horizon: {unreadable} unreadable frame(s) skipped");
    }
    if any_truth {
        let s = eval.summary();
        println!("frames {} (with a horizon {}), false alarms {}", s.frames, s.with_truth, s.false_alarms);
        println!("detection rate {:.2}%", 100.0 * s.detection_rate);
        println!(
            "position error px: median {:.3}, mean {:.3}, p95 {:.3}",
            s.median_position, s.mean_position, s.p95_position
        );
        println!("angle error deg: median {:.4}, mean {:.4}", s.median_angle.to_degrees(), s.mean_angle.to_degrees());
        println!("median ms per frame {:.3}", s.median_ms);
    }
    Ok(())
}
