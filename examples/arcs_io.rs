//! Shared by the `arcs_train` and `arcs_detect` examples: clips (image
//! folders, Y4M or MP4 videos) as rhvm-sensors frame sources.
// Each example uses part of it.
#![allow(dead_code)]

use rhvm::sensors::{CameraId, FrameSource, FrameTiming, ImageDirOptions, ImageDirSource, Mp4Source, Y4mReader};
use std::path::{Path, PathBuf};

/// A boxed error for the examples.
pub type BoxError = Box<dyn std::error::Error>;

/// Video file extensions read as clips.
pub const VIDEO_EXTENSIONS: [&str; 2] = ["y4m", "mp4"];

/// The clip name of a path: the folder name, or the file name without its extension.
pub fn clip_name(path: &Path) -> String {
    path.file_stem().map_or_else(|| path.display().to_string(), |s| s.to_string_lossy().into_owned())
}

/// Whether a path is a clip: a folder, or a file with a video extension.
pub fn is_clip(path: &Path) -> bool {
    path.is_dir()
        || path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| VIDEO_EXTENSIONS.iter().any(|v| v.eq_ignore_ascii_case(e)))
}

/// The clips in a data folder, sorted by name.
pub fn clips_in(dir: &Path) -> Result<Vec<PathBuf>, BoxError> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| is_clip(p))
        .collect();
    out.sort();
    Ok(out)
}

/// Opens a clip as a frame source; image folders are timed at `fps`.
pub fn open_clip(path: &Path, fps: f64) -> Result<Box<dyn FrameSource>, BoxError> {
    if path.is_dir() {
        let opts = ImageDirOptions { camera: CameraId(0), timing: FrameTiming::Fps { fps, t0: 0.0 } };
        return Ok(Box::new(ImageDirSource::open(path, opts)?));
    }
    match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("y4m") => Ok(Box::new(Y4mReader::open(path, CameraId(0))?)),
        Some("mp4") => Ok(Box::new(Mp4Source::open(path, CameraId(0))?)),
        _ => Err(format!("{}: not an image folder, .y4m or .mp4", path.display()).into()),
    }
}
