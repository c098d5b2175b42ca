//! Detects whale blows in thermal footage with a trained ARCS model.
//!
//! ```text
//! cargo run --release --example arcs_detect -- [--model testdata/arcs/model.json] [INPUT]
//!     [--fps 24] [--events OUT.jsonl] [--draw DIR]
//! ```
//!
//! `INPUT` is an image folder, a `.y4m` or an `.mp4` video; without it a
//! simulated clip (moderate sea, three blows, with the camera's motion as a
//! homography and the horizon for ranging) is used. The model defaults to
//! the pretrained one in `testdata/arcs/`. Writes one JSON line per
//! classified event (to `--events`, or stdout):
//! `{"clip", "start_frame", "end_frame", "bbox": [x, y, w, h], "score",
//! "label": "blow" | "other", "start_time_s", "end_time_s", "range_m", "bearing_deg"}`
//! (range and bearing only for the simulated clip, which knows its horizon).
//! `--draw DIR` writes, for each frame where a blow was reported, that frame
//! with the blow boxes (red) and the rejected events (blue).

#[path = "arcs_io.rs"]
mod arcs_io;

use arcs_io::{BoxError, clip_name, open_clip};
use clap::Parser;
use rhvm::arcs::ArcsModel;
use rhvm::arcs::dataset::{SeaState, SimClipSpec, rotation_homography, sim_clip_config};
use rhvm::arcs::detector::{BlowDetector, Detection, DetectorParams};
use rhvm::arcs::events::EventParams;
use rhvm::core::{GrayImage, RgbImage};
use rhvm::rades::{Camera, PerspectiveCamera, SeaGeometry};
use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(about = "Detect whale blows in thermal footage (ARCS)")]
struct Args {
    /// Model JSON (from arcs_train or arcs_sim_study).
    #[arg(long, default_value = "testdata/arcs/model.json")]
    model: PathBuf,
    /// Image folder, .y4m or .mp4; none = a simulated clip.
    input: Option<PathBuf>,
    /// Frame rate (image folders; the 16/48-frame counts scale with it).
    #[arg(long, default_value_t = 24.0)]
    fps: f64,
    /// Write the JSON lines here instead of stdout.
    #[arg(long)]
    events: Option<PathBuf>,
    /// Draw the frames with blows into this folder.
    #[arg(long)]
    draw: Option<PathBuf>,
    /// Seed of the simulated clip.
    #[arg(long, default_value_t = 4242)]
    seed: u64,
}

fn json_line(clip: &str, d: &Detection) -> serde_json::Value {
    serde_json::json!({
        "clip": clip, "start_frame": d.start_frame, "end_frame": d.end_frame, "bbox": d.bbox,
        "score": d.score, "label": if d.is_blow { "blow" } else { "other" },
        "start_time_s": d.start_time_s, "end_time_s": d.end_time_s,
        "range_m": d.range_m, "bearing_deg": d.bearing_rad.map(f64::to_degrees),
    })
}

fn draw(dir: &std::path::Path, frame: &GrayImage, index: usize, dets: &[Detection]) -> Result<(), BoxError> {
    let mut img = RgbImage::from_fn(frame.width(), frame.height(), |x, y| {
        let v = frame.get_pixel(x, y).0[0];
        rhvm::core::image::Rgb([v, v, v])
    });
    for d in dets {
        let c = if d.is_blow { [255, 40, 40] } else { [60, 120, 255] };
        let [x, y, w, h] = d.bbox;
        let (x1, y1) = ((x + w).min(img.width()) - 1, (y + h).min(img.height()) - 1);
        for xx in x..=x1 {
            img.put_pixel(xx, y, rhvm::core::image::Rgb(c));
            img.put_pixel(xx, y1, rhvm::core::image::Rgb(c));
        }
        for yy in y..=y1 {
            img.put_pixel(x, yy, rhvm::core::image::Rgb(c));
            img.put_pixel(x1, yy, rhvm::core::image::Rgb(c));
        }
    }
    img.save(dir.join(format!("{index:06}.png")))?;
    Ok(())
}

fn main() -> Result<(), BoxError> {
    let args = Args::parse();
    let text = std::fs::read_to_string(&args.model).map_err(|e| format!("{}: {e}", args.model.display()))?;
    let model = ArcsModel::from_json(&text)?;
    let params = DetectorParams { events: EventParams { fps: args.fps, ..EventParams::default() }, threshold: None };
    let mut out: Box<dyn Write> = match &args.events {
        Some(p) => Box::new(std::io::BufWriter::new(std::fs::File::create(p)?)),
        None => Box::new(std::io::stdout().lock()),
    };
    if let Some(d) = &args.draw {
        std::fs::create_dir_all(d)?;
    }
    let mut all = Vec::new();
    let mut ms = Vec::new();
    let clip;
    let emit = |frame: &GrayImage, i: usize, dets: &[Detection], all: &mut Vec<Detection>| -> Result<(), BoxError> {
        if let Some(dir) = &args.draw
            && dets.iter().any(|d| d.is_blow)
        {
            draw(dir, frame, i, dets)?;
        }
        all.extend_from_slice(dets);
        Ok(())
    };
    match &args.input {
        Some(path) => {
            clip = clip_name(path);
            let mut src = open_clip(path, args.fps)?;
            let info = src.info();
            let mut det = BlowDetector::new(model, params)?;
            let mut gray = GrayImage::new(info.width, info.height);
            let mut i = 0;
            while let Some(frame) = src.next_frame()? {
                frame.data.gray8_into(&mut gray);
                let t0 = Instant::now();
                let dets = det.process(&gray, frame.t, None, None)?.to_vec();
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
                emit(&gray, i, &dets, &mut all)?;
                i += 1;
            }
            let dets = det.finish()?.to_vec();
            emit(&gray, i.saturating_sub(1), &dets, &mut all)?;
        }
        None => {
            let spec = SimClipSpec {
                seed: args.seed,
                sea: SeaState::MODERATE,
                frames: 160,
                blows: 3,
                width: 640,
                height: 480,
                range_min_m: 500.0,
                range_max_m: 2000.0,
            };
            clip = spec.name();
            let cfg = sim_clip_config(&spec)?;
            let k = cfg.camera.matrix();
            let cam = Camera::Perspective(PerspectiveCamera::new(cfg.camera, SeaGeometry::new(cfg.mount.height_m)?)?);
            let blows: Vec<_> = cfg
                .events
                .iter()
                .filter(|e| e.kind == rhvm::sim::EventKind::Blow)
                .map(|e| (e.start_frame, e.range_m))
                .collect();
            eprintln!("simulated clip {clip}: blows (start frame, range m) {blows:?}");
            let mut sim = rhvm::sim::ThermalSimulator::new(cfg)?;
            let mut det = BlowDetector::new(model, params)?.with_camera(cam);
            let mut img = GrayImage::new(640, 480);
            let mut prev = None;
            for i in 0..spec.frames {
                let truth = sim.render_into(&mut img, i)?;
                let r = *truth.attitude.rotation_camera_from_global().matrix();
                let h = prev.map(|p| rotation_homography(&k, &p, &r));
                prev = Some(r);
                let t0 = Instant::now();
                let dets = det.process(&img, truth.t, h.as_ref(), truth.horizon.as_ref())?.to_vec();
                ms.push(t0.elapsed().as_secs_f64() * 1e3);
                emit(&img, i, &dets, &mut all)?;
            }
            let dets = det.finish()?.to_vec();
            emit(&img, spec.frames - 1, &dets, &mut all)?;
        }
    }
    for d in &all {
        writeln!(out, "{}", json_line(&clip, d))?;
    }
    out.flush()?;
    ms.sort_by(f64::total_cmp);
    let blows = all.iter().filter(|d| d.is_blow).count();
    eprintln!(
        "{clip}: {} frames, {} events classified, {blows} blows; median {:.1} ms per frame (smoothing + tracking + classification)",
        ms.len(),
        all.len(),
        ms.get(ms.len() / 2).copied().unwrap_or(0.0)
    );
    Ok(())
}
