//! From clips and labels to a training set, and the simulated study
//! (§6.3): events are matched to labels, described, and split by clip.
//!
//! **Matching.** An event matches a label of its clip when they share at
//! least one frame and, on at least half of the shared frames, the event's
//! centroid lies in the label's box grown by [`MATCH_MARGIN_PX`]. An event
//! matching a `blow` label is positive; every other event (matching another
//! kind, or nothing: sea clutter) is negative. A blow is **detected** when
//! at least one of its matching events is classified a blow.

use crate::descriptor::{DESCRIPTOR_LEN, FEATURE_NAMES, descriptor_into};
use crate::events::{Event, EventExtractor, EventParams};
use crate::labels::{Label, LabelKind, check_labels_in_clip, labels_from_sim};
use crate::{ArcsError, Dataset, Result};
use nalgebra::Matrix3;
use rhvm_core::GrayImage;
use rhvm_sim::{EventKind, Preset, ThermalConfig, ThermalEvent, ThermalSimulator};
use serde::{Deserialize, Serialize};

/// Margin (pixels) around a label's box when matching events to it.
pub const MATCH_MARGIN_PX: f64 = 2.0;

/// The events of one clip with their labels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClipEvents {
    /// Clip name.
    pub clip: String,
    /// Frames in the clip.
    pub frames: usize,
    /// The extracted events.
    pub events: Vec<Event>,
    /// The clip's labels.
    pub labels: Vec<Label>,
}

/// The label an event matches, as an index into `labels` (see the module docs).
#[must_use]
pub fn match_event(event: &Event, labels: &[Label]) -> Option<usize> {
    let mut best: Option<(usize, usize)> = None;
    for (li, l) in labels.iter().enumerate() {
        let (mut shared, mut inside) = (0usize, 0usize);
        for o in &event.observations {
            if l.contains_frame(o.frame) {
                shared += 1;
                if l.contains_point(o.features.centroid, MATCH_MARGIN_PX) {
                    inside += 1;
                }
            }
        }
        if shared > 0 && 2 * inside >= shared && inside > 0 {
            // prefer blows, then the label with the most frames inside
            let key = inside + if l.kind == LabelKind::Blow { 1 << 30 } else { 0 };
            if best.is_none_or(|(_, k)| key > k) {
                best = Some((li, key));
            }
        }
    }
    best.map(|(i, _)| i)
}

/// Where a descriptor came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EventInfo {
    /// Clip name.
    pub clip: String,
    /// Index of the clip in the list given to [`build_dataset`].
    pub clip_index: usize,
    /// Track id.
    pub track_id: u64,
    /// First frame.
    pub start_frame: usize,
    /// Last frame.
    pub end_frame: usize,
    /// The matched label's index in its clip's labels, and its kind.
    pub label: Option<(usize, LabelKind)>,
}

/// Descriptors and labels of every event of `clips` (positive: matches a
/// blow label), with where each came from. Labels are checked against each
/// clip's length first.
///
/// # Errors
/// [`ArcsError::LabelBeyondClip`] for a label past its clip's end;
/// [`ArcsError::EmptyData`] when no clip has an event; descriptor errors.
pub fn build_dataset(clips: &[ClipEvents], params: &EventParams) -> Result<(Dataset, Vec<EventInfo>)> {
    let mut features = Vec::new();
    let mut labels = Vec::new();
    let mut infos = Vec::new();
    let mut d = vec![0.0f32; DESCRIPTOR_LEN];
    for (ci, c) in clips.iter().enumerate() {
        check_labels_in_clip(&c.labels, &c.clip, c.frames, u32::MAX, u32::MAX)?;
        for ev in &c.events {
            descriptor_into(ev, params, &mut d)?;
            let m = match_event(ev, &c.labels);
            features.extend_from_slice(&d);
            labels.push(m.is_some_and(|i| c.labels[i].kind == LabelKind::Blow));
            infos.push(EventInfo {
                clip: c.clip.clone(),
                clip_index: ci,
                track_id: ev.track_id,
                start_frame: ev.start_frame(),
                end_frame: ev.end_frame(),
                label: m.map(|i| (i, c.labels[i].kind)),
            });
        }
    }
    if labels.is_empty() {
        return Err(ArcsError::EmptyData { what: "events in the clips" });
    }
    let names = FEATURE_NAMES.iter().map(|s| (*s).to_owned()).collect();
    let data = Dataset::from_flat(features, DESCRIPTOR_LEN, labels, names)?;
    Ok((data, infos))
}

/// Event-level results on a set of clips at one threshold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EventMetrics {
    /// Blow labels in the clips.
    pub blows: usize,
    /// Blow labels with at least one extracted event.
    pub blows_tracked: usize,
    /// Blow labels with at least one event classified a blow.
    pub blows_detected: usize,
    /// Negative events.
    pub negatives: usize,
    /// Negative events classified not a blow.
    pub negatives_rejected: usize,
    /// Negative events that match a distractor label (wave, bird, …).
    pub distractors: usize,
    /// Of those, classified not a blow.
    pub distractors_rejected: usize,
    /// Positive events (matching a blow).
    pub positive_events: usize,
    /// Positive events classified a blow.
    pub positive_events_detected: usize,
}

impl EventMetrics {
    /// Blows detected / blow labels.
    #[must_use]
    pub fn detection_rate(&self) -> f64 {
        ratio(self.blows_detected, self.blows)
    }

    /// Blows detected / blows with an extracted event.
    #[must_use]
    pub fn detection_rate_tracked(&self) -> f64 {
        ratio(self.blows_detected, self.blows_tracked)
    }

    /// Negative events rejected / negative events.
    #[must_use]
    pub fn rejection_rate(&self) -> f64 {
        ratio(self.negatives_rejected, self.negatives)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { f64::NAN } else { a as f64 / b as f64 }
}

/// Event-level metrics of `scores` (one per event of `infos`, in order) at `threshold`.
///
/// # Errors
/// [`ArcsError::LabelCount`] when `scores` and `infos` differ in length.
pub fn event_metrics(
    clips: &[ClipEvents],
    infos: &[EventInfo],
    scores: &[f64],
    threshold: f64,
) -> Result<EventMetrics> {
    if scores.len() != infos.len() {
        return Err(ArcsError::LabelCount { labels: infos.len(), rows: scores.len() });
    }
    let mut m = EventMetrics {
        blows: 0,
        blows_tracked: 0,
        blows_detected: 0,
        negatives: 0,
        negatives_rejected: 0,
        distractors: 0,
        distractors_rejected: 0,
        positive_events: 0,
        positive_events_detected: 0,
    };
    let mut state: Vec<Vec<(bool, bool)>> = clips.iter().map(|c| vec![(false, false); c.labels.len()]).collect();
    for (info, &s) in infos.iter().zip(scores) {
        let pos = s >= threshold;
        match info.label {
            Some((li, LabelKind::Blow)) => {
                m.positive_events += 1;
                m.positive_events_detected += usize::from(pos);
                if let Some(st) = state.get_mut(info.clip_index).and_then(|v| v.get_mut(li)) {
                    st.0 = true;
                    st.1 |= pos;
                }
            }
            other => {
                m.negatives += 1;
                m.negatives_rejected += usize::from(!pos);
                if other.is_some() {
                    m.distractors += 1;
                    m.distractors_rejected += usize::from(!pos);
                }
            }
        }
    }
    for (c, st) in clips.iter().zip(&state) {
        for (l, &(tracked, detected)) in c.labels.iter().zip(st) {
            if l.kind == LabelKind::Blow {
                m.blows += 1;
                m.blows_tracked += usize::from(tracked);
                m.blows_detected += usize::from(detected);
            }
        }
    }
    Ok(m)
}

/// A sea state of the simulated study: the environment of a thermal preset
/// with its wind, wave clutter and glint set (the preset's own frames are
/// not changed: this only builds new configurations).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SeaState {
    /// Name.
    pub name: &'static str,
    /// Wind speed, m/s (plume drift and break-up).
    pub wind_mps: f64,
    /// Wave clutter contrast, K.
    pub wave_clutter_k: f32,
    /// Dominant wave length, m.
    pub wave_length_m: f32,
    /// Sun-glint clutter, K.
    pub sun_glint_k: f32,
    /// Fog extinction, 1/m.
    pub beta_per_m: f64,
    /// Number of breaking waves per 100 frames.
    pub waves_per_100: f64,
    /// Blow temperature excess is drawn in `[6, 10] K` times this (1 for
    /// the simulator's presets; below 1 for faint blows: far, small, or in
    /// warm water where the plume is barely warmer than the sea).
    pub blow_contrast: f32,
}

impl SeaState {
    /// `thermal-calm`'s environment (Beaufort 2).
    pub const CALM: Self = Self {
        name: "calm",
        wind_mps: 3.0,
        wave_clutter_k: 0.7,
        wave_length_m: 6.0,
        sun_glint_k: 0.0,
        beta_per_m: 2.0e-4,
        waves_per_100: 1.0,
        blow_contrast: 1.0,
    };
    /// Between the two presets (Beaufort 4).
    pub const MODERATE: Self = Self {
        name: "moderate",
        wind_mps: 7.0,
        wave_clutter_k: 1.1,
        wave_length_m: 8.0,
        sun_glint_k: 2.0,
        beta_per_m: 1.5e-4,
        waves_per_100: 1.8,
        blow_contrast: 1.0,
    };
    /// `thermal-windy`'s environment (Beaufort 6).
    pub const WINDY: Self = Self {
        name: "windy",
        wind_mps: 12.0,
        wave_clutter_k: 1.6,
        wave_length_m: 10.0,
        sun_glint_k: 4.0,
        beta_per_m: 1.0e-4,
        waves_per_100: 2.5,
        blow_contrast: 1.0,
    };
    /// Between moderate and windy, with more glint (Beaufort 5).
    pub const FRESH: Self = Self {
        name: "fresh",
        wind_mps: 9.5,
        wave_clutter_k: 1.35,
        wave_length_m: 9.0,
        sun_glint_k: 3.0,
        beta_per_m: 1.2e-4,
        waves_per_100: 2.2,
        blow_contrast: 1.0,
    };
    /// The hard study's calm sea: `CALM` with faint blows (2.4–4 K, as warm
    /// as the breaking waves).
    pub const CALM_FAINT: Self = Self { name: "calm-faint", blow_contrast: 0.4, ..Self::CALM };
    /// The hard study's moderate sea: `MODERATE` with faint blows.
    pub const MODERATE_FAINT: Self = Self { name: "moderate-faint", blow_contrast: 0.4, ..Self::MODERATE };
    /// Rougher than `thermal-windy` (Beaufort 7): stronger clutter and glint,
    /// twice the breaking waves, faint blows.
    pub const ROUGH_FAINT: Self = Self {
        name: "rough-faint",
        wind_mps: 15.0,
        wave_clutter_k: 2.2,
        wave_length_m: 12.0,
        sun_glint_k: 6.0,
        beta_per_m: 1.0e-4,
        waves_per_100: 5.0,
        blow_contrast: 0.4,
    };
}

/// One simulated clip of the study.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimClipSpec {
    /// Seed of the scene and of its events.
    pub seed: u64,
    /// Sea state.
    pub sea: SeaState,
    /// Frames.
    pub frames: usize,
    /// Blows in the clip (evenly spaced, random rise 9–34 frames at 24 fps).
    pub blows: usize,
    /// Frame size.
    pub width: u32,
    /// Frame height.
    pub height: u32,
    /// Blow ranges are drawn in `[range_min_m, range_max_m]`.
    pub range_min_m: f64,
    /// Upper end of the blow ranges.
    pub range_max_m: f64,
}

impl SimClipSpec {
    /// The clip's name, `"<sea>-<seed>"`.
    #[must_use]
    pub fn name(&self) -> String {
        format!("{}-{}", self.sea.name, self.seed)
    }
}

/// SplitMix64, the seeded stream of the clip's script.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.uniform()
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// The thermal configuration of a study clip: the camera, mount and motion
/// of `thermal-windy` (or `thermal-calm` for the calm sea), the sea state's
/// environment, and a script of `blows` blows (rise 9–34 frames, §6.2.1)
/// with breaking waves, a bird, a kelp patch and a breach as distractors.
///
/// # Errors
/// A simulator error for an impossible specification (too small, too few frames).
pub fn sim_clip_config(spec: &SimClipSpec) -> Result<ThermalConfig> {
    let sim_err = |e: rhvm_sim::SimError| ArcsError::InvalidParameter { name: "sim", reason: e.to_string() };
    if spec.frames < 60 {
        return Err(ArcsError::InvalidParameter { name: "frames", reason: format!("{} < 60", spec.frames) });
    }
    if !(spec.range_min_m > 0.0 && spec.range_max_m >= spec.range_min_m) {
        return Err(ArcsError::InvalidParameter { name: "range_m", reason: "need 0 < min ≤ max".into() });
    }
    let preset = if spec.sea.wind_mps < 5.0 { Preset::ThermalCalm } else { Preset::ThermalWindy };
    let mut cfg = ThermalConfig::from_preset_sized(preset, spec.seed, spec.width, spec.height).map_err(sim_err)?;
    let s = &spec.sea;
    cfg.preset = Some(format!("arcs-study-{}", s.name));
    cfg.wind_mps = s.wind_mps;
    cfg.wave_clutter_k = s.wave_clutter_k;
    cfg.wave_length_m = s.wave_length_m;
    cfg.sun_glint_k = s.sun_glint_k;
    cfg.beta_per_m = s.beta_per_m;
    cfg.clip_frames = spec.frames;
    let mut rng = Rng(spec.seed ^ 0xa7c5_0000_0000_0011);
    let windy = s.wind_mps >= 8.0;
    let half = 0.17;
    let mut events = Vec::new();
    let mut id = 1u16;
    let mut push = |e: ThermalEvent, events: &mut Vec<ThermalEvent>| {
        events.push(ThermalEvent { id, ..e });
        id += 1;
    };
    let slot = (spec.frames - 40) / spec.blows.max(1);
    for k in 0..spec.blows {
        let rise = 9 + rng.below(26);
        let decay = (rise as f64 * if windy { rng.range(0.6, 1.0) } else { rng.range(1.0, 1.6) }).round() as usize;
        let start = 4 + k * slot + rng.below((slot / 4).max(1));
        push(
            ThermalEvent {
                id: 0,
                kind: EventKind::Blow,
                start_frame: start,
                rise_frames: rise,
                decay_frames: decay.max(4),
                range_m: rng.range(spec.range_min_m, spec.range_max_m),
                bearing_rad: rng.range(-half, half),
                size_m: rng.range(4.0, 9.0),
                delta_k: rng.range(6.0, 10.0) as f32 * s.blow_contrast,
                altitude_m: 0.0,
                lateral_mps: 0.0,
            },
            &mut events,
        );
    }
    let n_waves = (s.waves_per_100 * spec.frames as f64 / 100.0).round() as usize;
    for _ in 0..n_waves {
        push(
            ThermalEvent {
                id: 0,
                kind: EventKind::Wave,
                start_frame: rng.below(spec.frames - 30),
                rise_frames: 2 + rng.below(4),
                decay_frames: 4 + rng.below(10),
                range_m: rng.range(150.0, 1500.0),
                bearing_rad: rng.range(-half, half),
                size_m: rng.range(4.0, 14.0),
                delta_k: rng.range(1.5, 3.5) as f32,
                altitude_m: 0.0,
                lateral_mps: 0.0,
            },
            &mut events,
        );
    }
    push(
        ThermalEvent {
            id: 0,
            kind: EventKind::Bird,
            start_frame: rng.below(spec.frames - 50),
            rise_frames: 1,
            decay_frames: 40,
            range_m: rng.range(150.0, 800.0),
            bearing_rad: rng.range(-half, half),
            size_m: rng.range(0.6, 1.4),
            delta_k: rng.range(8.0, 14.0) as f32,
            altitude_m: rng.range(3.0, 20.0),
            lateral_mps: if rng.uniform() < 0.5 { -12.0 } else { 12.0 },
        },
        &mut events,
    );
    push(
        ThermalEvent {
            id: 0,
            kind: EventKind::Kelp,
            start_frame: rng.below(20),
            rise_frames: 24,
            decay_frames: spec.frames,
            range_m: rng.range(200.0, 900.0),
            bearing_rad: rng.range(-half, half),
            size_m: rng.range(3.0, 8.0),
            delta_k: rng.range(1.0, 2.0) as f32,
            altitude_m: 0.0,
            lateral_mps: 0.3,
        },
        &mut events,
    );
    push(
        ThermalEvent {
            id: 0,
            kind: EventKind::Breach,
            start_frame: rng.below(spec.frames - 40),
            rise_frames: 4 + rng.below(5),
            decay_frames: 10 + rng.below(12),
            range_m: rng.range(400.0, 2000.0),
            bearing_rad: rng.range(-half, half),
            size_m: rng.range(3.0, 7.0),
            delta_k: rng.range(3.0, 5.0) as f32,
            altitude_m: 0.0,
            lateral_mps: 0.0,
        },
        &mut events,
    );
    cfg.events = events;
    cfg.validate().map_err(sim_err)?;
    Ok(cfg)
}

/// The homography mapping frame `t` to frame `t + 1` for a camera that only
/// rotates (eq. 6.11): `H = K R_CG(t+1) R_CG(t)ᵀ K⁻¹`.
#[must_use]
pub fn rotation_homography(k: &Matrix3<f64>, r_cg_t: &Matrix3<f64>, r_cg_t1: &Matrix3<f64>) -> Matrix3<f64> {
    let kinv = k.try_inverse().unwrap_or_else(Matrix3::identity);
    k * r_cg_t1 * r_cg_t.transpose() * kinv
}

/// Renders a simulated clip and extracts its events, with the camera's
/// rotation from the simulator's truth as the per-frame homography (the
/// IMU of a real system, eq. 6.12). `each_frame` sees every frame with its
/// truth (for pictures or the detector); return `false` to stop early.
///
/// # Errors
/// Simulator and extraction errors.
pub fn run_sim_clip(
    spec: &SimClipSpec,
    params: &EventParams,
    mut each_frame: impl FnMut(&GrayImage, &rhvm_sim::ThermalFrameTruth, Option<&Matrix3<f64>>) -> bool,
) -> Result<ClipEvents> {
    let sim_err = |e: rhvm_sim::SimError| ArcsError::InvalidParameter { name: "sim", reason: e.to_string() };
    let cfg = sim_clip_config(spec)?;
    let k = cfg.camera.matrix();
    let mut sim = ThermalSimulator::new(cfg).map_err(sim_err)?;
    let mut ex = EventExtractor::new(EventParams { fps: sim.config().fps, ..*params })?;
    let mut img = GrayImage::new(spec.width, spec.height);
    let mut events = Vec::new();
    let mut prev: Option<Matrix3<f64>> = None;
    let mut n = 0;
    for i in 0..spec.frames {
        let truth = sim.render_into(&mut img, i).map_err(sim_err)?;
        let r = *truth.attitude.rotation_camera_from_global().matrix();
        let h = prev.map(|p| rotation_homography(&k, &p, &r));
        prev = Some(r);
        ex.process(&img, h.as_ref())?;
        events.extend_from_slice(ex.ready());
        n = i + 1;
        if !each_frame(&img, &truth, h.as_ref()) {
            break;
        }
    }
    events.extend(ex.finish());
    let labels = labels_from_sim(&spec.name(), &sim.event_labels(n).map_err(sim_err)?);
    Ok(ClipEvents { clip: spec.name(), frames: n, events, labels })
}

/// The simulated study (§6.3 on the simulator): training and test clips,
/// split by clip, with different seeds and sea states.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudyConfig {
    /// Training clips.
    pub train: Vec<SimClipSpec>,
    /// Test clips.
    pub test: Vec<SimClipSpec>,
    /// Event extraction.
    pub events: EventParams,
    /// Training.
    pub training: crate::TrainConfig,
    /// At most this many training negatives are kept (a seeded random
    /// subset), to bound the O(n²) Tomek search; 0 keeps all.
    pub max_train_negatives: usize,
    /// Seed of that subset.
    pub seed: u64,
}

impl StudyConfig {
    /// The hard study: like [`StudyConfig::standard`] but every blow is
    /// faint (0.4× contrast: 2.4–4 K, the breaking waves' 1.5–3.5 K);
    /// training alternates calm-faint and rough-faint seas, the test cycles
    /// moderate-faint (never seen in training) and rough-faint.
    #[must_use]
    pub fn hard(n_train: usize, n_test: usize, frames: usize, width: u32, height: u32) -> Self {
        let mut c = Self::standard(n_train, n_test, frames, width, height);
        for (i, s) in c.train.iter_mut().enumerate() {
            s.sea = [SeaState::CALM_FAINT, SeaState::ROUGH_FAINT][i % 2];
            s.seed += 2000;
        }
        for (i, s) in c.test.iter_mut().enumerate() {
            s.sea = [SeaState::MODERATE_FAINT, SeaState::ROUGH_FAINT][i % 2];
            s.seed += 2000;
        }
        c
    }

    /// The study of `docs/arcs.md`: 640×480 clips of `frames` frames with
    /// three blows each at 500–2000 m; `n_train` training clips alternating
    /// calm and windy seas (seeds 1000+), `n_test` test clips cycling
    /// moderate, fresh, calm and windy seas (seeds 2000+): the test seas
    /// include two states never seen in training.
    #[must_use]
    pub fn standard(n_train: usize, n_test: usize, frames: usize, width: u32, height: u32) -> Self {
        let spec = |seed: u64, sea: SeaState| SimClipSpec {
            seed,
            sea,
            frames,
            blows: 3,
            width,
            height,
            range_min_m: 500.0,
            range_max_m: 2000.0,
        };
        let train_seas = [SeaState::CALM, SeaState::WINDY];
        let test_seas = [SeaState::MODERATE, SeaState::FRESH, SeaState::CALM, SeaState::WINDY];
        Self {
            train: (0..n_train).map(|i| spec(1000 + i as u64, train_seas[i % 2])).collect(),
            test: (0..n_test).map(|i| spec(2000 + i as u64, test_seas[i % 4])).collect(),
            events: EventParams::default(),
            training: crate::TrainConfig::default(),
            max_train_negatives: 2000,
            seed: 0xa5c5,
        }
    }
}

/// The events, descriptors and labels of a list of simulated clips.
#[derive(Debug, Clone)]
pub struct Split {
    /// The clips' events and labels.
    pub clips: Vec<ClipEvents>,
    /// One row per event.
    pub data: Dataset,
    /// Where each row came from.
    pub infos: Vec<EventInfo>,
}

/// Renders and extracts every clip of `specs` and builds their dataset.
/// `progress` is called after each clip.
///
/// # Errors
/// As [`run_sim_clip`] and [`build_dataset`].
pub fn simulate_split(
    specs: &[SimClipSpec],
    params: &EventParams,
    mut progress: impl FnMut(&ClipEvents),
) -> Result<Split> {
    let mut clips = Vec::with_capacity(specs.len());
    for s in specs {
        let c = run_sim_clip(s, params, |_, _, _| true)?;
        progress(&c);
        clips.push(c);
    }
    let (data, infos) = build_dataset(&clips, params)?;
    Ok(Split { clips, data, infos })
}

/// Keeps every positive and at most `max` negatives (a seeded random
/// subset, in their original order); `max = 0` keeps all.
#[must_use]
pub fn cap_negatives(data: &Dataset, max: usize, seed: u64) -> Vec<usize> {
    let neg: Vec<usize> = (0..data.len()).filter(|&i| !data.labels[i]).collect();
    if max == 0 || neg.len() <= max {
        return (0..data.len()).collect();
    }
    let mut rng = Rng(seed);
    let mut pool = neg;
    // partial Fisher–Yates
    for i in 0..max {
        let j = i + rng.below(pool.len() - i);
        pool.swap(i, j);
    }
    let mut keep: Vec<usize> = pool[..max].to_vec();
    keep.extend((0..data.len()).filter(|&i| data.labels[i]));
    keep.sort_unstable();
    keep
}

/// What [`run_study`] measured.
#[derive(Debug, Clone)]
pub struct StudyReport {
    /// Training clips' events (before the negative cap).
    pub train_split: Split,
    /// Test clips' events.
    pub test_split: Split,
    /// Rows of the training split used for training.
    pub train_rows: Vec<usize>,
    /// With and without Tomek cleaning, evaluated on the test events (Fig. 6.9).
    pub comparison: crate::CleaningComparison,
    /// Event-level test results of the model trained with cleaning, at its
    /// operating point (chosen on the training data's out-of-fold scores).
    pub test_metrics: EventMetrics,
    /// The same for the model trained without cleaning.
    pub test_metrics_no_clean: EventMetrics,
    /// Event-level results on the training clips (in-sample, at the same threshold).
    pub train_metrics: EventMetrics,
}

/// Runs the whole study: simulate, extract, describe, train with and
/// without cleaning, evaluate on the held-out clips.
///
/// # Errors
/// Any error of the stages.
pub fn run_study(cfg: &StudyConfig, mut progress: impl FnMut(&str, &ClipEvents)) -> Result<StudyReport> {
    let train_split = simulate_split(&cfg.train, &cfg.events, |c| progress("train", c))?;
    let test_split = simulate_split(&cfg.test, &cfg.events, |c| progress("test", c))?;
    let train_rows = cap_negatives(&train_split.data, cfg.max_train_negatives, cfg.seed);
    let train_data = train_split.data.subset(&train_rows);
    let comparison = crate::compare_cleaning(&train_data, &test_split.data, &cfg.training)?;
    let thr = comparison.with_cleaning.model.threshold;
    let test_metrics = event_metrics(&test_split.clips, &test_split.infos, &comparison.with_eval.scores, thr)?;
    let thr_nc = comparison.without_cleaning.model.threshold;
    let test_metrics_no_clean =
        event_metrics(&test_split.clips, &test_split.infos, &comparison.without_eval.scores, thr_nc)?;
    let train_scores = crate::evaluate(&comparison.with_cleaning.model, &train_split.data)?.scores;
    let train_metrics = event_metrics(&train_split.clips, &train_split.infos, &train_scores, thr)?;
    Ok(StudyReport {
        train_split,
        test_split,
        train_rows,
        comparison,
        test_metrics,
        test_metrics_no_clean,
        train_metrics,
    })
}
