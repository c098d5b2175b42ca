//! The per-frame metadata record the station sends beside the video
//! (thesis §3.1.2: horizon, detections, IMU), with the overlay geometry
//! (zone edge, range rings) as image polylines so the client can draw them
//! sharp at any video bitrate.

use rhvm_rades::Polyline;
use serde::{Deserialize, Serialize};

/// The horizon as the tracker reports it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct HorizonRecord {
    /// Row at x = 0, pixels.
    pub y_left: f64,
    /// Row at x = width − 1, pixels.
    pub y_right: f64,
    /// Detector confidence in [0, 1].
    pub confidence: f64,
    /// Tracker verdict (`tracking`, `coasting`, …, lower case).
    pub status: String,
}

/// A range ring's visible pieces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RingRecord {
    /// Range, metres.
    pub range_m: f64,
    /// Visible pieces, integer pixels.
    pub pieces: Vec<Vec<[i32; 2]>>,
    /// Where its label goes.
    pub label: Option<[i32; 2]>,
}

/// One detection with its range and zone verdict.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DetectionRecord {
    /// Track identifier (stable across frames).
    pub track: u32,
    /// Class (`buoy`, `boat`, `blow`, …).
    pub kind: String,
    /// Pixel column of the reference point.
    pub x: f64,
    /// Pixel row of the reference point (its sea contact).
    pub y: f64,
    /// Range on the sea surface, metres, when the camera is posed.
    pub range_m: Option<f64>,
    /// Bearing from the optical axis, degrees (positive right).
    pub bearing_deg: Option<f64>,
    /// Inside the mitigation zone.
    pub inside_zone: bool,
}

/// Everything the client needs for one frame, sent for every processed
/// frame whether or not its picture is sent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameRecord {
    /// Camera index.
    pub camera: u16,
    /// Frame index in that camera's stream.
    pub frame: u64,
    /// Frame time, seconds.
    pub t: f64,
    /// Frame width, pixels.
    pub width: u32,
    /// Frame height, pixels.
    pub height: u32,
    /// The tracked horizon (`None` when lost).
    pub horizon: Option<HorizonRecord>,
    /// Roll from the horizon, degrees.
    pub roll_deg: Option<f64>,
    /// Pitch from the horizon, degrees.
    pub pitch_deg: Option<f64>,
    /// Camera height used for ranging, metres.
    pub height_m: f64,
    /// Mitigation-zone radius, metres.
    pub zone_radius_m: f64,
    /// The zone's edge: visible pieces, integer pixels.
    pub zone: Vec<Vec<[i32; 2]>>,
    /// Range rings.
    pub rings: Vec<RingRecord>,
    /// Detections.
    pub detections: Vec<DetectionRecord>,
    /// Whether the picture was dehazed.
    pub dehaze: bool,
    /// Processing time of this frame, ms.
    pub ms: f64,
    /// The sensors crate's binary record (`rhvm_sensors::FrameMetadata`),
    /// base64, as the thesis sends it.
    pub record: String,
}

impl FrameRecord {
    /// Whether any detection is inside the zone.
    #[must_use]
    pub fn any_inside(&self) -> bool {
        self.detections.iter().any(|d| d.inside_zone)
    }
}

/// Perpendicular distance of `p` from the line through `a` and `b`.
fn dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l = dx.hypot(dy);
    if l < 1e-12 {
        return (p[0] - a[0]).hypot(p[1] - a[1]);
    }
    ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / l
}

/// Ramer–Douglas–Peucker simplification of `pts` to within `tol` pixels:
/// the kept points are a subsequence that includes both ends, and every
/// dropped point is within `tol` of the segment that replaces it.
#[must_use]
pub fn simplify(pts: &[[f64; 2]], tol: f64) -> Vec<[f64; 2]> {
    if pts.len() <= 2 {
        return pts.to_vec();
    }
    let mut keep = vec![false; pts.len()];
    keep[0] = true;
    keep[pts.len() - 1] = true;
    let mut stack = vec![(0usize, pts.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let mut best = (0.0, 0usize);
        for (i, p) in pts.iter().enumerate().take(b).skip(a + 1) {
            let d = dist(*p, pts[a], pts[b]);
            if d > best.0 {
                best = (d, i);
            }
        }
        if best.0 > tol {
            keep[best.1] = true;
            stack.push((a, best.1));
            stack.push((best.1, b));
        }
    }
    pts.iter().zip(&keep).filter(|(_, k)| **k).map(|(p, _)| *p).collect()
}

/// A polyline's pieces, simplified to `tol` pixels and rounded.
#[must_use]
pub fn pieces_from_polyline(pl: &Polyline, tol: f64) -> Vec<Vec<[i32; 2]>> {
    pl.pieces()
        .filter(|s| s.len() >= 2)
        .map(|s| {
            let pts: Vec<[f64; 2]> = s.iter().map(|p| [p.x, p.y]).collect();
            simplify(&pts, tol).iter().map(|p| [p[0].round() as i32, p[1].round() as i32]).collect()
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplify_keeps_ends_and_tolerance() {
        // A circle arc sampled finely: every dropped point lies within tol.
        let pts: Vec<[f64; 2]> = (0..=200)
            .map(|i| {
                let a = f64::from(i) / 200.0 * 3.0;
                [300.0 + 200.0 * a.cos(), 300.0 + 120.0 * a.sin()]
            })
            .collect();
        let tol = 1.0;
        let s = simplify(&pts, tol);
        assert_eq!(s[0], pts[0]);
        assert_eq!(*s.last().unwrap(), *pts.last().unwrap());
        assert!(s.len() < 40, "{} points kept", s.len());
        // Brute force: each original point is within tol of the kept chain.
        for p in &pts {
            let d = s.windows(2).map(|w| seg_dist(*p, w[0], w[1])).fold(f64::INFINITY, f64::min);
            assert!(d <= tol + 1e-9, "{p:?} is {d} px off");
        }
        // A straight line collapses to its ends.
        let line: Vec<[f64; 2]> = (0..50).map(|i| [f64::from(i), 2.0 * f64::from(i)]).collect();
        assert_eq!(simplify(&line, 0.1).len(), 2);
    }

    fn seg_dist(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l2 = dx * dx + dy * dy;
        let t = if l2 == 0.0 { 0.0 } else { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0) };
        (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
    }
}
