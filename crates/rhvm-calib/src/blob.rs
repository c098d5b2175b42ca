//! A circular-blob detector with sub-pixel centres, for circle grids.
//!
//! The method follows OpenCV's `SimpleBlobDetector`, written from its
//! description: the image is binarised at a ladder of thresholds; each
//! binary image is labelled into 4-connected components, and each
//! component's area and second moments are accumulated in the same pass.
//! Components are kept when they look like a filled ellipse (area within a
//! range, inertia ratio `λ_min/λ_max` above a bound, and the fill ratio
//! `area / (4π·√(λ1·λ2))` close to 1, which rejects rings, corners and the
//! board's outline) and do not touch the image border. Components of
//! consecutive thresholds whose centres coincide are grouped; a group seen
//! at enough thresholds is a blob.
//!
//! The centre is then refined to sub-pixel accuracy by the grey-level
//! centroid over the blob's bounding box grown by two pixels, with weights
//! `clamp((I − b)/(f − b), 0, 1)` from the local background `b` (the mean of
//! the window's border) and foreground `f` (the blob's brightest decile).
//! For an anti-aliased image this is the centroid of the circle's
//! coverage, i.e. of its elliptical image.

use crate::error::CalibError;
use rhvm_core::GrayImage;

/// Which way round the circles are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Polarity {
    /// Light circles on a dark board (the thermal-friendly board of thesis
    /// §3.2.1.2, and the simulator's).
    #[default]
    LightOnDark,
    /// Dark circles on a light board (OpenCV's printed pattern).
    DarkOnLight,
}

/// Blob-detector parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlobParams {
    /// Circle polarity.
    pub polarity: Polarity,
    /// First threshold (grey level).
    pub min_threshold: u8,
    /// Last threshold (grey level).
    pub max_threshold: u8,
    /// Threshold step (grey levels).
    pub threshold_step: u8,
    /// Minimum blob area, pixels.
    pub min_area: u32,
    /// Maximum blob area, as a fraction of the image area.
    pub max_area_fraction: f64,
    /// Minimum inertia ratio `λ_min/λ_max` (1 for a circle; a circle seen
    /// at 70° obliquity gives about 0.12).
    pub min_inertia_ratio: f64,
    /// Maximum deviation of the fill ratio from 1.
    pub max_fill_deviation: f64,
    /// Number of thresholds at which a blob must be seen.
    pub min_repeatability: usize,
}

impl Default for BlobParams {
    fn default() -> Self {
        Self {
            polarity: Polarity::LightOnDark,
            min_threshold: 30,
            max_threshold: 230,
            threshold_step: 15,
            min_area: 9,
            max_area_fraction: 0.02,
            min_inertia_ratio: 0.1,
            max_fill_deviation: 0.2,
            min_repeatability: 2,
        }
    }
}

impl BlobParams {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`CalibError::InvalidParameter`] for an empty threshold ladder, a zero
    /// step or repeatability, or a ratio out of range.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |name: &'static str, reason: &str| Err(CalibError::InvalidParameter { name, reason: reason.into() });
        if self.threshold_step == 0 {
            return bad("threshold_step", "must be at least 1");
        }
        if self.min_threshold >= self.max_threshold {
            return bad("min_threshold", "must be below max_threshold");
        }
        if self.min_repeatability == 0 {
            return bad("min_repeatability", "must be at least 1");
        }
        if !(self.max_area_fraction > 0.0 && self.max_area_fraction <= 1.0) {
            return bad("max_area_fraction", "must be in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.min_inertia_ratio) {
            return bad("min_inertia_ratio", "must be in [0, 1]");
        }
        if !(self.max_fill_deviation > 0.0 && self.max_fill_deviation.is_finite()) {
            return bad("max_fill_deviation", "must be positive");
        }
        Ok(())
    }
}

/// A detected blob.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Blob {
    /// Sub-pixel centre `(x, y)`, pixels.
    pub centre: [f64; 2],
    /// Area at the middle threshold of its group, pixels.
    pub area: f64,
    /// Equivalent diameter `2·√(area/π)`, pixels.
    pub diameter: f64,
    /// Number of thresholds at which it was seen.
    pub repeats: usize,
}

#[derive(Debug, Clone, Copy, Default)]
struct Moments {
    n: f64,
    sx: f64,
    sy: f64,
    sxx: f64,
    syy: f64,
    sxy: f64,
    x0: u32,
    y0: u32,
    x1: u32,
    y1: u32,
    border: bool,
}

impl Moments {
    fn add_run(&mut self, y: u32, xa: u32, xb: u32, w: u32, h: u32) {
        // Pixels xa..=xb on row y.
        let n = f64::from(xb - xa + 1);
        let (a, b) = (f64::from(xa), f64::from(xb));
        let yf = f64::from(y);
        let s1 = 0.5 * (a + b) * n;
        let s2 = (b * (b + 1.0) * (2.0 * b + 1.0) - (a - 1.0) * a * (2.0 * a - 1.0)) / 6.0;
        if self.n == 0.0 {
            self.x0 = xa;
            self.x1 = xb;
            self.y0 = y;
            self.y1 = y;
        }
        self.n += n;
        self.sx += s1;
        self.sy += yf * n;
        self.sxx += s2;
        self.syy += yf * yf * n;
        self.sxy += yf * s1;
        self.x0 = self.x0.min(xa);
        self.x1 = self.x1.max(xb);
        self.y0 = self.y0.min(y);
        self.y1 = self.y1.max(y);
        if xa == 0 || xb + 1 == w || y == 0 || y + 1 == h {
            self.border = true;
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Candidate {
    cx: f64,
    cy: f64,
    area: f64,
    bbox: [u32; 4],
}

fn find_root(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

/// Reusable scratch for [`detect_blobs_into`].
#[derive(Debug, Default, Clone)]
pub struct BlobWorkspace {
    runs: Vec<(u32, u32, u32, u32)>,
    parent: Vec<u32>,
    moments: Vec<Moments>,
    candidates: Vec<Vec<Candidate>>,
}

/// Components of `img > t` (or `< t` for dark blobs) as run-length
/// union-find; pushes filtered candidates.
fn components(img: &GrayImage, t: u8, p: &BlobParams, ws: &mut BlobWorkspace, out: &mut Vec<Candidate>) {
    let (w, h) = img.dimensions();
    let buf: &[u8] = img.as_raw();
    let light = p.polarity == Polarity::LightOnDark;
    ws.runs.clear();
    ws.parent.clear();
    let mut prev_start = 0usize;
    let mut prev_end = 0usize;
    for y in 0..h {
        let row = &buf[(y * w) as usize..((y + 1) * w) as usize];
        let cur_start = ws.runs.len();
        let mut x = 0usize;
        let wu = w as usize;
        while x < wu {
            let on = |v: u8| if light { v > t } else { v < t };
            if !on(row[x]) {
                x += 1;
                continue;
            }
            let xa = x;
            while x < wu && on(row[x]) {
                x += 1;
            }
            let xb = x - 1;
            let id = ws.parent.len() as u32;
            ws.parent.push(id);
            ws.runs.push((y, xa as u32, xb as u32, id));
            // 4-connectivity with the previous row's runs overlapping [xa, xb].
            let mut k = prev_start;
            while k < prev_end {
                let (_, pa, pb, pid) = ws.runs[k];
                if (pb as usize) < xa {
                    prev_start = k + 1;
                    k += 1;
                    continue;
                }
                if pa as usize > xb {
                    break;
                }
                let ra = find_root(&mut ws.parent, pid);
                let rb = find_root(&mut ws.parent, id);
                if ra != rb {
                    let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
                    ws.parent[hi as usize] = lo;
                }
                k += 1;
            }
            // Runs ending at or before xb cannot touch the next run of this row.
            while prev_start < prev_end && (ws.runs[prev_start].2 as usize) < xb {
                prev_start += 1;
            }
        }
        prev_start = cur_start;
        prev_end = ws.runs.len();
    }
    let n = ws.parent.len();
    ws.moments.clear();
    ws.moments.resize(n, Moments::default());
    for i in 0..ws.runs.len() {
        let (y, xa, xb, id) = ws.runs[i];
        let r = find_root(&mut ws.parent, id);
        ws.moments[r as usize].add_run(y, xa, xb, w, h);
    }
    let max_area = p.max_area_fraction * f64::from(w) * f64::from(h);
    for (i, m) in ws.moments.iter().enumerate() {
        if ws.parent[i] != i as u32 || m.n < f64::from(p.min_area) || m.n > max_area || m.border {
            continue;
        }
        let cx = m.sx / m.n;
        let cy = m.sy / m.n;
        // Central second moments (+1/12 for the pixel's own extent).
        let mxx = m.sxx / m.n - cx * cx + 1.0 / 12.0;
        let myy = m.syy / m.n - cy * cy + 1.0 / 12.0;
        let mxy = m.sxy / m.n - cx * cy;
        let tr = mxx + myy;
        let det = mxx * myy - mxy * mxy;
        if det <= 0.0 {
            continue;
        }
        let disc = (0.25 * tr * tr - det).max(0.0).sqrt();
        let (l1, l2) = (0.5 * tr + disc, 0.5 * tr - disc);
        if l2 / l1 < p.min_inertia_ratio {
            continue;
        }
        let fill = m.n / (4.0 * std::f64::consts::PI * det.sqrt());
        if (fill - 1.0).abs() > p.max_fill_deviation {
            continue;
        }
        out.push(Candidate { cx, cy, area: m.n, bbox: [m.x0, m.y0, m.x1, m.y1] });
    }
}

/// Detects circular blobs (see the [module documentation](self)).
///
/// # Errors
/// [`CalibError::InvalidParameter`] for bad parameters and
/// [`CalibError::InvalidImage`] for an image smaller than 8×8.
pub fn detect_blobs(img: &GrayImage, params: &BlobParams) -> crate::Result<Vec<Blob>> {
    let mut ws = BlobWorkspace::default();
    let mut out = Vec::new();
    detect_blobs_into(img, params, &mut ws, &mut out)?;
    Ok(out)
}

/// [`detect_blobs`] with reusable scratch and output.
///
/// # Errors
/// As [`detect_blobs`].
pub fn detect_blobs_into(
    img: &GrayImage,
    params: &BlobParams,
    ws: &mut BlobWorkspace,
    out: &mut Vec<Blob>,
) -> crate::Result<()> {
    params.validate()?;
    let (w, h) = img.dimensions();
    if w < 8 || h < 8 {
        return Err(CalibError::InvalidImage { view: None, width: w, height: h, reason: "smaller than 8×8" });
    }
    out.clear();
    let mut levels = Vec::new();
    let mut t = u32::from(params.min_threshold);
    while t <= u32::from(params.max_threshold) {
        levels.push(t as u8);
        t += u32::from(params.threshold_step);
    }
    ws.candidates.resize_with(levels.len(), Vec::new);
    let mut cands = std::mem::take(&mut ws.candidates);
    for (k, &t) in levels.iter().enumerate() {
        cands[k].clear();
        components(img, t, params, ws, &mut cands[k]);
    }
    // Group across thresholds: a group holds candidates whose centres lie
    // within half the smaller equivalent radius... of each other.
    struct Group {
        members: Vec<Candidate>,
    }
    let mut groups: Vec<Group> = Vec::new();
    for level in &cands {
        for c in level {
            let r = (c.area / std::f64::consts::PI).sqrt();
            let hit = groups.iter_mut().find(|g| {
                let Some(l) = g.members.last() else { return false };
                let rl = (l.area / std::f64::consts::PI).sqrt();
                (l.cx - c.cx).powi(2) + (l.cy - c.cy).powi(2) < (0.5 * r.min(rl)).powi(2)
            });
            match hit {
                Some(g) => g.members.push(*c),
                None => groups.push(Group { members: vec![*c] }),
            }
        }
    }
    ws.candidates = cands;
    let light = params.polarity == Polarity::LightOnDark;
    for g in &groups {
        if g.members.len() < params.min_repeatability {
            continue;
        }
        // The largest member (lowest threshold for light blobs) bounds the blob.
        let big = g.members.iter().fold(g.members[0], |a, b| if b.area > a.area { *b } else { a });
        let mid = g.members[g.members.len() / 2];
        let centre = grey_centroid(img, big.bbox, light).unwrap_or([mid.cx, mid.cy]);
        out.push(Blob {
            centre,
            area: mid.area,
            diameter: 2.0 * (mid.area / std::f64::consts::PI).sqrt(),
            repeats: g.members.len(),
        });
    }
    Ok(())
}

/// Grey-level centroid over `bbox` grown by 2 px (see the module docs).
fn grey_centroid(img: &GrayImage, bbox: [u32; 4], light: bool) -> Option<[f64; 2]> {
    let (w, h) = img.dimensions();
    let x0 = bbox[0].checked_sub(2)?;
    let y0 = bbox[1].checked_sub(2)?;
    let x1 = bbox[2] + 2;
    let y1 = bbox[3] + 2;
    if x1 >= w || y1 >= h {
        return None;
    }
    let buf: &[u8] = img.as_raw();
    let val = |x: u32, y: u32| -> f64 {
        let v = f64::from(buf[(y * w + x) as usize]);
        if light { v } else { 255.0 - v }
    };
    let mut border = 0.0;
    let mut nb = 0.0;
    for x in x0..=x1 {
        border += val(x, y0) + val(x, y1);
        nb += 2.0;
    }
    for y in y0 + 1..y1 {
        border += val(x0, y) + val(x1, y);
        nb += 2.0;
    }
    let bg = border / nb;
    let mut hist = [0u32; 256];
    for y in bbox[1]..=bbox[3] {
        for x in bbox[0]..=bbox[2] {
            hist[val(x, y) as usize] += 1;
        }
    }
    let total: u32 = hist.iter().sum();
    let mut acc = 0;
    let mut fg = 255.0;
    for v in (0..256).rev() {
        acc += hist[v];
        if acc * 10 >= total {
            fg = v as f64;
            break;
        }
    }
    let span = fg - bg;
    if span < 5.0 {
        return None;
    }
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for y in y0..=y1 {
        let row = &buf[(y * w) as usize..((y + 1) * w) as usize];
        for x in x0..=x1 {
            let v = f64::from(row[x as usize]);
            let v = if light { v } else { 255.0 - v };
            let wgt = ((v - bg) / span).clamp(0.0, 1.0);
            sw += wgt;
            sx += wgt * f64::from(x);
            sy += wgt * f64::from(y);
        }
    }
    (sw > 0.0).then(|| [sx / sw, sy / sw])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Anti-aliased disc of radius r at (cx, cy): 8×8 supersampling.
    fn disc(img: &mut GrayImage, cx: f64, cy: f64, r: f64, fg: u8) {
        let (w, h) = img.dimensions();
        for y in 0..h {
            for x in 0..w {
                let mut c = 0;
                for sy in 0..8 {
                    for sx in 0..8 {
                        let px = f64::from(x) + (f64::from(sx) + 0.5) / 8.0 - 0.5;
                        let py = f64::from(y) + (f64::from(sy) + 0.5) / 8.0 - 0.5;
                        if (px - cx).powi(2) + (py - cy).powi(2) <= r * r {
                            c += 1;
                        }
                    }
                }
                if c > 0 {
                    let bg = f64::from(img.get_pixel(x, y)[0]);
                    let v = bg + (f64::from(fg) - bg) * f64::from(c) / 64.0;
                    img.put_pixel(x, y, rhvm_core::image::Luma([v.round() as u8]));
                }
            }
        }
    }

    #[test]
    fn subpixel_centres_of_discs_both_polarities() {
        let centres = [(20.3, 21.7, 6.0), (50.55, 18.2, 4.5), (35.9, 45.05, 8.2)];
        for (pol, bg, fg) in [(Polarity::LightOnDark, 30u8, 220u8), (Polarity::DarkOnLight, 220, 30)] {
            let mut img = GrayImage::from_pixel(72, 64, rhvm_core::image::Luma([bg]));
            for &(x, y, r) in &centres {
                disc(&mut img, x, y, r, fg);
            }
            let params = BlobParams { polarity: pol, max_area_fraction: 0.1, ..BlobParams::default() };
            let blobs = detect_blobs(&img, &params).unwrap();
            assert_eq!(blobs.len(), 3, "{pol:?}: {blobs:?}");
            for &(x, y, r) in &centres {
                let b = blobs
                    .iter()
                    .min_by(|a, b| {
                        let da = (a.centre[0] - x).hypot(a.centre[1] - y);
                        let db = (b.centre[0] - x).hypot(b.centre[1] - y);
                        da.total_cmp(&db)
                    })
                    .unwrap();
                let e = (b.centre[0] - x).hypot(b.centre[1] - y);
                assert!(e < 0.03, "{pol:?} centre error {e} px at r = {r}");
                assert!((b.diameter - 2.0 * r).abs() < 1.5, "diameter {} vs {}", b.diameter, 2.0 * r);
            }
        }
    }

    #[test]
    fn rejects_non_circles_and_border_blobs() {
        let mut img = GrayImage::from_pixel(64, 64, rhvm_core::image::Luma([20]));
        // A thin bar (inertia ratio ≪ 0.1), a ring, a blob cut by the border.
        for y in 10..12 {
            for x in 5..50 {
                img.put_pixel(x, y, rhvm_core::image::Luma([200]));
            }
        }
        for y in 20..60u32 {
            for x in 10..50u32 {
                let d = (f64::from(x) - 30.0).hypot(f64::from(y) - 40.0);
                if (12.0..15.0).contains(&d) {
                    img.put_pixel(x, y, rhvm_core::image::Luma([200]));
                }
            }
        }
        disc(&mut img, 62.0, 5.0, 5.0, 200);
        let blobs = detect_blobs(&img, &BlobParams::default()).unwrap();
        assert!(blobs.is_empty(), "{blobs:?}");
    }

    #[test]
    fn bad_input() {
        let img = GrayImage::new(4, 4);
        assert!(matches!(detect_blobs(&img, &BlobParams::default()), Err(CalibError::InvalidImage { .. })));
        let p = BlobParams { threshold_step: 0, ..BlobParams::default() };
        assert!(detect_blobs(&GrayImage::new(16, 16), &p).is_err());
    }
}
