//! Trains an ARCS blow classifier on labelled thermal clips.
//!
//! ```text
//! cargo run --release --example arcs_train -- --data DIR --out model.json [--folds 5] [--ratio 4]
//!     [--no-clean] [--report DIR] [--fps 24] [--holdout 0.3]
//! ```
//!
//! `DIR` holds the clips — image folders, `.y4m` or `.mp4` videos, each
//! named by its clip — and `labels.csv` (`clip,start_frame,end_frame,x,y,w,h,kind`,
//! see `docs/formats.md`). A labels line pointing past its clip's frames is
//! an error naming the line. The last `--holdout` fraction of the clips
//! (by name, at least one when there are two or more) is held out: the
//! model is trained on the rest and evaluated on it. Prints the
//! cross-validation and held-out metrics as JSON and writes `roc.png` and
//! `tomek_ranking.png` into `--report`. A data folder from the simulator:
//! `cargo run --release --example arcs_sim_study -- --export DIR --train 4`.

#[path = "arcs_io.rs"]
mod arcs_io;

use arcs_io::{BoxError, clip_name, clips_in, open_clip};
use clap::Parser;
use plotters::prelude::*;
use rhvm::arcs::dataset::{ClipEvents, build_dataset, event_metrics};
use rhvm::arcs::events::{EventExtractor, EventParams};
use rhvm::arcs::labels::{check_labels_in_clip, read_labels_csv};
use rhvm::arcs::{TrainConfig, evaluate, tomek_ranking, train};
use rhvm::core::GrayImage;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(about = "Train the ARCS blow classifier (Tomek cleaning, KNN undersampling, RBF SVM)")]
struct Args {
    /// Folder of clips and labels.csv.
    #[arg(long)]
    data: PathBuf,
    /// Where to write the model (JSON).
    #[arg(long)]
    out: PathBuf,
    /// Cross-validation folds.
    #[arg(long, default_value_t = 5)]
    folds: usize,
    /// Negatives per positive after undersampling (r).
    #[arg(long, default_value_t = 4.0)]
    ratio: f64,
    /// Skip Tomek-link cleaning.
    #[arg(long)]
    no_clean: bool,
    /// Folder for the ROC and ranking plots.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Frame rate of the footage (image folders are timed at it; the
    /// 16/48-frame counts scale with it).
    #[arg(long, default_value_t = 24.0)]
    fps: f64,
    /// Fraction of the clips held out for evaluation.
    #[arg(long, default_value_t = 0.3)]
    holdout: f64,
    /// At most this many training negatives (seeded subset; 0 = all).
    #[arg(long, default_value_t = 2000)]
    max_negatives: usize,
}

fn extract(path: &std::path::Path, fps: f64, labels: &[rhvm::arcs::labels::Label]) -> Result<ClipEvents, BoxError> {
    let clip = clip_name(path);
    let mut src = open_clip(path, fps)?;
    let info = src.info();
    let params = EventParams { fps, ..EventParams::default() };
    let mut ex = EventExtractor::new(params)?;
    let mut gray = GrayImage::new(info.width, info.height);
    let mut events = Vec::new();
    let mut n = 0;
    while let Some(frame) = src.next_frame()? {
        frame.data.gray8_into(&mut gray);
        ex.process(&gray, None)?;
        events.extend_from_slice(ex.ready());
        n += 1;
    }
    events.extend(ex.finish());
    check_labels_in_clip(labels, &clip, n, info.width, info.height)?;
    let labels = labels.iter().filter(|l| l.clip == clip).cloned().collect();
    eprintln!("{clip}: {n} frames, {} events", events.len());
    Ok(ClipEvents { clip, frames: n, events, labels })
}

fn main() -> Result<(), BoxError> {
    let args = Args::parse();
    if !(0.0..1.0).contains(&args.holdout) {
        return Err("--holdout must be in [0, 1)".into());
    }
    let labels = read_labels_csv(args.data.join("labels.csv"))?;
    let paths = clips_in(&args.data)?;
    if paths.is_empty() {
        return Err(format!("{}: no clips (image folders, .y4m, .mp4)", args.data.display()).into());
    }
    for l in &labels {
        if !paths.iter().any(|p| clip_name(p) == l.clip) {
            return Err(format!("labels line {}: no clip `{}` in {}", l.line, l.clip, args.data.display()).into());
        }
    }
    let clips = paths.iter().map(|p| extract(p, args.fps, &labels)).collect::<Result<Vec<_>, _>>()?;
    let n_hold = if clips.len() >= 2 { ((clips.len() as f64 * args.holdout).round() as usize).max(1) } else { 0 };
    let (train_clips, test_clips) = clips.split_at(clips.len() - n_hold);
    let params = EventParams { fps: args.fps, ..EventParams::default() };
    let (train_all, _) = build_dataset(train_clips, &params)?;
    let keep = rhvm::arcs::dataset::cap_negatives(&train_all, args.max_negatives, 7);
    let train_set = train_all.subset(&keep);
    let cfg = TrainConfig { folds: args.folds, ratio: args.ratio, clean: !args.no_clean, ..TrainConfig::default() };
    let report = train(&train_set, &cfg)?;
    let model = &report.model;
    std::fs::write(&args.out, model.to_json()?)?;
    let mut out = serde_json::json!({
        "model": args.out.display().to_string(),
        "train": {"clips": train_clips.len(), "positives": train_set.n_positive(), "negatives": train_set.len() - train_set.n_positive()},
        "cv": {"auc": report.cv_auc, "folds": args.folds, "threshold": model.threshold, "c": model.c, "gamma": model.svm.gamma,
               "tpr": report.operating_point.tpr(), "tnr": report.operating_point.tnr(),
               "tomek_removed": report.tomek_removed, "n_support": report.n_support},
    });
    let mut roc = vec![("cross-validation (out of fold)", report.cv_roc.clone(), report.cv_auc, BLUE)];
    if !test_clips.is_empty() {
        let (test_set, infos) = build_dataset(test_clips, &params)?;
        if test_set.n_positive() > 0 && test_set.n_positive() < test_set.len() {
            let ev = evaluate(model, &test_set)?;
            let m = event_metrics(test_clips, &infos, &ev.scores, model.threshold)?;
            out["held_out"] = serde_json::json!({
                "clips": test_clips.iter().map(|c| c.clip.clone()).collect::<Vec<_>>(), "auc": ev.auc,
                "blows": m.blows, "blows_detected": m.blows_detected, "detection_rate": m.detection_rate(),
                "negatives": m.negatives, "rejection_rate": m.rejection_rate(),
            });
            roc.push(("held-out clips", ev.roc.clone(), ev.auc, RED));
        } else {
            out["held_out"] = serde_json::json!({"note": "held-out clips need blow and non-blow events"});
        }
    }
    println!("{}", serde_json::to_string_pretty(&out)?);
    if let Some(dir) = &args.report {
        std::fs::create_dir_all(dir)?;
        for c in ["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "crates/rhvm-rades/assets/DejaVuSansMono-Bold.ttf"]
        {
            if let Ok(bytes) = std::fs::read(c) {
                let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, leaked).map_err(|_| "font")?;
                break;
            }
        }
        let path = dir.join("roc.png");
        let root = BitMapBackend::new(&path, (560, 480)).into_drawing_area();
        root.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("ARCS ROC", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..1f64, 0f64..1.0001f64)?;
        chart.configure_mesh().x_desc("false positive rate").y_desc("true positive rate").draw()?;
        for (name, pts, auc, colour) in roc {
            chart
                .draw_series(LineSeries::new(pts.iter().map(|p| (p.fpr, p.tpr)), colour.stroke_width(2)))?
                .label(format!("{name} (AUC {auc:.3})"))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2)));
        }
        chart.configure_series_labels().position(SeriesLabelPosition::LowerRight).background_style(WHITE).draw()?;
        root.present()?;
        let ranks = tomek_ranking(&train_set)?;
        let path = dir.join("tomek_ranking.png");
        let n = ranks.len();
        let root = BitMapBackend::new(&path, (520, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let max = ranks.iter().map(|r| r.links).fold(1.0, f64::max) * 1.05;
        let mut chart = ChartBuilder::on(&root)
            .caption("Tomek links per feature (fewest first)", ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(150)
            .build_cartesian_2d(0f64..max, 0..n)?;
        let names: Vec<String> = ranks.iter().map(|r| r.name.clone()).collect();
        chart
            .configure_mesh()
            .y_labels(n)
            .y_label_formatter(&|i| names.get(n.saturating_sub(1 + *i)).cloned().unwrap_or_default())
            .y_label_style(("sans-serif", 11))
            .disable_y_mesh()
            .draw()?;
        chart.draw_series(
            ranks
                .iter()
                .enumerate()
                .map(|(i, r)| Rectangle::new([(0.0, n - 1 - i), (r.links, n - i)], BLUE.mix(0.7).filled())),
        )?;
        root.present()?;
    }
    Ok(())
}
