//! Box filter in `O(1)` per pixel (running sums) and the guided filter of
//! He, Sun & Tang, "Guided image filtering" (ECCV 2010), Algorithm 1.

/// Scratch space of the box and guided filters.
#[derive(Debug, Clone, Default)]
pub(crate) struct GuidedScratch {
    colsum: Vec<f32>,
    vert: Vec<f32>,
    inv_cx: Vec<f32>,
    mean_i: Vec<f32>,
    mean_p: Vec<f32>,
    prod: Vec<f32>,
    mean_ip: Vec<f32>,
    mean_ii: Vec<f32>,
    a: Vec<f32>,
    b: Vec<f32>,
    small_i: Vec<f32>,
    small_p: Vec<f32>,
    small_a: Vec<f32>,
    small_b: Vec<f32>,
    xw: Vec<(usize, usize, f32)>,
    row_a: Vec<f32>,
    row_b: Vec<f32>,
    acc: Vec<f32>,
    acc16: Vec<u16>,
}

/// Mean of `src` (`w × h`) over the square of radius `r`, clipped to the
/// image (each output divided by the number of pixels it saw).
pub(crate) fn box_mean(src: &[f32], w: usize, h: usize, r: usize, s: &mut GuidedScratch, dst: &mut [f32]) {
    if w == 0 || h == 0 {
        return;
    }
    let (colsum, vert, inv_cx) = (&mut s.colsum, &mut s.vert, &mut s.inv_cx);
    colsum.clear();
    colsum.resize(w, 0.0);
    vert.clear();
    vert.resize(w, 0.0);
    inv_cx.clear();
    inv_cx.extend((0..w).map(|x| 1.0 / ((x + r).min(w - 1) - x.saturating_sub(r) + 1) as f32));
    let row = |y: usize| &src[y * w..(y + 1) * w];
    for y in 0..=r.min(h - 1) {
        for (c, &v) in colsum.iter_mut().zip(row(y)) {
            *c += v;
        }
    }
    for (y, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
        if y > 0 {
            if y + r < h {
                for (c, &v) in colsum.iter_mut().zip(row(y + r)) {
                    *c += v;
                }
            }
            if y > r {
                for (c, &v) in colsum.iter_mut().zip(row(y - r - 1)) {
                    *c -= v;
                }
            }
        }
        let inv_cy = 1.0 / ((y + r).min(h - 1) - y.saturating_sub(r) + 1) as f32;
        for (v, &c) in vert.iter_mut().zip(colsum.iter()) {
            *v = c * inv_cy;
        }
        // Horizontal running sum, in f64 so that it does not drift.
        let mut acc = 0f64;
        for &v in &vert[..=r.min(w - 1)] {
            acc += f64::from(v);
        }
        for x in 0..w {
            if x > 0 {
                if x + r < w {
                    acc += f64::from(vert[x + r]);
                }
                if x > r {
                    acc -= f64::from(vert[x - r - 1]);
                }
            }
            out[x] = acc as f32 * inv_cx[x];
        }
    }
}

/// The guided filter's averaged coefficients `mean(a)`, `mean(b)` with
/// `a = cov(I, p) / (var(I) + ε)` and `b = mean(p) − a·mean(I)`, all means
/// over the square of radius `r`, so that the output is `mean(a)·I + mean(b)`.
#[allow(clippy::too_many_arguments)]
fn guided_coefficients(
    guide: &[f32],
    p: &[f32],
    w: usize,
    h: usize,
    r: usize,
    eps: f32,
    s: &mut GuidedScratch,
    mean_a: &mut Vec<f32>,
    mean_b: &mut Vec<f32>,
) {
    let n = w * h;
    let take = |v: &mut Vec<f32>| {
        let mut t = std::mem::take(v);
        t.clear();
        t.resize(n, 0.0);
        t
    };
    let (mut mean_i, mut mean_p, mut prod, mut mean_ip, mut mean_ii, mut a, mut b) = (
        take(&mut s.mean_i),
        take(&mut s.mean_p),
        take(&mut s.prod),
        take(&mut s.mean_ip),
        take(&mut s.mean_ii),
        take(&mut s.a),
        take(&mut s.b),
    );
    mean_a.clear();
    mean_a.resize(n, 0.0);
    mean_b.clear();
    mean_b.resize(n, 0.0);
    box_mean(guide, w, h, r, s, &mut mean_i);
    box_mean(p, w, h, r, s, &mut mean_p);
    for ((q, &g), &v) in prod.iter_mut().zip(guide).zip(p) {
        *q = g * v;
    }
    box_mean(&prod, w, h, r, s, &mut mean_ip);
    for (q, &g) in prod.iter_mut().zip(guide) {
        *q = g * g;
    }
    box_mean(&prod, w, h, r, s, &mut mean_ii);
    for i in 0..n {
        let var = (mean_ii[i] - mean_i[i] * mean_i[i]).max(0.0);
        let cov = mean_ip[i] - mean_i[i] * mean_p[i];
        let ai = cov / (var + eps);
        a[i] = ai;
        b[i] = mean_p[i] - ai * mean_i[i];
    }
    box_mean(&a, w, h, r, s, mean_a);
    box_mean(&b, w, h, r, s, mean_b);
    (s.mean_i, s.mean_p, s.prod, s.mean_ip, s.mean_ii, s.a, s.b) = (mean_i, mean_p, prod, mean_ip, mean_ii, a, b);
}

/// The guided filter (He et al. 2010, Algorithm 1): `q = mean(a)·I + mean(b)`.
/// `guide` and `p` are `w × h`.
/// The exact guided filter with a grey guide (the reference of the tests;
/// the pipeline uses [`fast_guided_filter_rgb`]).
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn guided_filter(
    guide: &[f32],
    p: &[f32],
    w: usize,
    h: usize,
    r: usize,
    eps: f32,
    s: &mut GuidedScratch,
    dst: &mut [f32],
) {
    if w * h == 0 {
        return;
    }
    let (mut ma, mut mb) = (std::mem::take(&mut s.small_a), std::mem::take(&mut s.small_b));
    guided_coefficients(guide, p, w, h, r, eps, s, &mut ma, &mut mb);
    for (((d, &g), &a), &b) in dst.iter_mut().zip(guide).zip(&ma).zip(&mb) {
        *d = a * g + b;
    }
    (s.small_a, s.small_b) = (ma, mb);
}

/// Block means of `src` (`w × h`) over `f × f` blocks (clipped at the edges).
fn downsample(src: &[f32], w: usize, h: usize, f: usize, acc: &mut Vec<f32>, dst: &mut Vec<f32>) -> (usize, usize) {
    downsample_rows(w, h, f, 1, acc, dst, |y, acc: &mut [f32]| {
        for (a, &v) in acc.iter_mut().zip(&src[y * w..(y + 1) * w]) {
            *a += v;
        }
    })
}

/// Block means of `f × f` blocks (partial at the right and bottom edges):
/// `add_row(y, acc)` adds source row `y` (`c` samples per pixel, summed)
/// into the accumulator row; the `f` rows of a block are summed first
/// (element-wise, vectorised), then each block of `c f` sums once.
fn downsample_rows(
    w: usize,
    h: usize,
    f: usize,
    c: usize,
    acc: &mut Vec<f32>,
    dst: &mut Vec<f32>,
    mut add_row: impl FnMut(usize, &mut [f32]),
) -> (usize, usize) {
    let (ws, hs) = (w.div_ceil(f), h.div_ceil(f));
    dst.clear();
    dst.resize(ws * hs, 0.0);
    acc.clear();
    acc.resize(c * w, 0.0);
    for (ys, drow) in dst.chunks_exact_mut(ws).enumerate() {
        acc.iter_mut().for_each(|a| *a = 0.0);
        let rows = ys * f..((ys + 1) * f).min(h);
        let ny = rows.len() as f32;
        for y in rows {
            add_row(y, acc);
        }
        for (xs, (d, block)) in drow.iter_mut().zip(acc.chunks(c * f)).enumerate() {
            let nx = ((w - xs * f).min(f) * c) as f32;
            *d = block.iter().sum::<f32>() / (nx * ny);
        }
    }
    (ws, hs)
}
/// The fast guided filter (He & Sun, arXiv:1505.00996, 2015): the
/// coefficients are computed on images subsampled by `f` (block means) with
/// radius `max(1, r / f)`, then upsampled bilinearly and applied to the
/// full-resolution guide. `f = 1` is the exact guided filter.
/// [`fast_guided_filter`] guided by an RGB image (interleaved bytes; guide
/// `(R + G + B) / 765`) without building a full-size guide: the guide is
/// averaged straight from the bytes on the subsampled grid and recomputed
/// per pixel in the upsampling. Output clamped to `[lo, hi]`. `f = 1` is the
/// exact guided filter.
#[allow(clippy::too_many_arguments)]
pub(crate) fn fast_guided_filter_rgb(
    rgb: &[u8],
    p: &[f32],
    w: usize,
    h: usize,
    r: usize,
    eps: f32,
    f: usize,
    (lo, hi): (f32, f32),
    s: &mut GuidedScratch,
    dst: &mut [f32],
) {
    if w * h == 0 {
        return;
    }
    let f = f.max(1);
    let mut acc = std::mem::take(&mut s.acc);
    let (mut gi, mut gp) = (std::mem::take(&mut s.small_i), std::mem::take(&mut s.small_p));
    // Block means of (R + G + B) / 765: the f rows of a block are summed in
    // u16 lanes (f · 255 < 2^16 for f ≤ 257), then each block of 3f sums.
    let (ws, hs) = (w.div_ceil(f), h.div_ceil(f));
    if f <= 257 {
        let mut acc16 = std::mem::take(&mut s.acc16);
        gi.clear();
        gi.resize(ws * hs, 0.0);
        for (ys, drow) in gi.chunks_exact_mut(ws).enumerate() {
            acc16.clear();
            acc16.resize(3 * w, 0);
            let rows = ys * f..((ys + 1) * f).min(h);
            let ny = rows.len() as f32;
            for y in rows {
                for (a, &v) in acc16.iter_mut().zip(&rgb[3 * w * y..3 * w * (y + 1)]) {
                    *a += u16::from(v);
                }
            }
            for (xs, (d, block)) in drow.iter_mut().zip(acc16.chunks(3 * f)).enumerate() {
                let nx = (w - xs * f).min(f) as f32;
                *d = block.iter().map(|&v| u32::from(v)).sum::<u32>() as f32 / (765.0 * nx * ny);
            }
        }
        s.acc16 = acc16;
    } else {
        downsample_rows(w, h, f, 3, &mut acc, &mut gi, |y, acc: &mut [f32]| {
            for (a, &v) in acc.iter_mut().zip(&rgb[3 * w * y..3 * w * (y + 1)]) {
                *a += f32::from(v);
            }
        });
        gi.iter_mut().for_each(|v| *v /= 255.0);
    }
    downsample(p, w, h, f, &mut acc, &mut gp);
    let (mut ma, mut mb) = (std::mem::take(&mut s.small_a), std::mem::take(&mut s.small_b));
    guided_coefficients(&gi, &gp, ws, hs, (r / f).max(1), eps, s, &mut ma, &mut mb);
    upsample_coefficients(&ma, &mb, ws, hs, w, h, f, s, dst, |y, x0, n, out: &mut [f32]| {
        for (o, px) in out.iter_mut().zip(rgb[3 * (w * y + x0)..3 * (w * y + x0 + n)].chunks_exact(3)) {
            *o = f32::from(u16::from(px[0]) + u16::from(px[1]) + u16::from(px[2])) * (1.0 / 765.0);
        }
    });
    for v in dst.iter_mut() {
        *v = v.clamp(lo, hi);
    }
    (s.small_i, s.small_p, s.small_a, s.small_b, s.acc) = (gi, gp, ma, mb, acc);
}

/// The fast guided filter with a grey guide (the reference of the tests).
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn fast_guided_filter(
    guide: &[f32],
    p: &[f32],
    w: usize,
    h: usize,
    r: usize,
    eps: f32,
    f: usize,
    s: &mut GuidedScratch,
    dst: &mut [f32],
) {
    if f <= 1 {
        guided_filter(guide, p, w, h, r, eps, s, dst);
        return;
    }
    if w * h == 0 {
        return;
    }
    let mut acc = std::mem::take(&mut s.acc);
    let (mut gi, mut gp) = (std::mem::take(&mut s.small_i), std::mem::take(&mut s.small_p));
    let (ws, hs) = downsample(guide, w, h, f, &mut acc, &mut gi);
    downsample(p, w, h, f, &mut acc, &mut gp);
    let (mut ma, mut mb) = (std::mem::take(&mut s.small_a), std::mem::take(&mut s.small_b));
    guided_coefficients(&gi, &gp, ws, hs, (r / f).max(1), eps, s, &mut ma, &mut mb);
    upsample_coefficients(&ma, &mb, ws, hs, w, h, f, s, dst, |y, x0, n, out: &mut [f32]| {
        out[..n].copy_from_slice(&guide[y * w + x0..y * w + x0 + n]);
    });
    (s.small_i, s.small_p, s.small_a, s.small_b, s.acc) = (gi, gp, ma, mb, acc);
}

/// `dst = a·I + b` with the coefficient means `ma`, `mb` (`ws × hs`)
/// bilinearly upsampled by `f` (full pixel x sits at `(x + 0.5)/f − 0.5` on
/// the grid); `guide_row(y, x0, n, out)` writes guide pixels `x0..x0 + n` of
/// row `y` into `out`. The horizontal weights are computed once; each output
/// row first blends the two grid rows around it, then interpolates along
/// the row, 256 pixels at a time.
#[allow(clippy::too_many_arguments)]
fn upsample_coefficients(
    ma: &[f32],
    mb: &[f32],
    ws: usize,
    hs: usize,
    w: usize,
    h: usize,
    f: usize,
    s: &mut GuidedScratch,
    dst: &mut [f32],
    mut guide_row: impl FnMut(usize, usize, usize, &mut [f32]),
) {
    let coord = |x: usize, n: usize| {
        let u = ((x as f32 + 0.5) / f as f32 - 0.5).clamp(0.0, (n - 1) as f32);
        let i0 = (u as usize).min(n - 1);
        (i0, (i0 + 1).min(n - 1), u - i0 as f32)
    };
    s.xw.clear();
    s.xw.extend((0..w).map(|x| coord(x, ws)));
    s.row_a.clear();
    s.row_a.resize(ws, 0.0);
    s.row_b.clear();
    s.row_b.resize(ws, 0.0);
    let mut g = [0f32; 256];
    for y in 0..h {
        let (y0, y1, fy) = coord(y, hs);
        for (((ra, rb), (a0, a1)), (b0, b1)) in s
            .row_a
            .iter_mut()
            .zip(s.row_b.iter_mut())
            .zip(ma[y0 * ws..(y0 + 1) * ws].iter().zip(&ma[y1 * ws..(y1 + 1) * ws]))
            .zip(mb[y0 * ws..(y0 + 1) * ws].iter().zip(&mb[y1 * ws..(y1 + 1) * ws]))
        {
            *ra = a0 + fy * (a1 - a0);
            *rb = b0 + fy * (b1 - b0);
        }
        let out = &mut dst[y * w..(y + 1) * w];
        for (k, (oc, xc)) in out.chunks_mut(256).zip(s.xw.chunks(256)).enumerate() {
            guide_row(y, 256 * k, oc.len(), &mut g);
            for ((o, &gv), &(x0, x1, fx)) in oc.iter_mut().zip(&g).zip(xc) {
                let a = s.row_a[x0] + fx * (s.row_a[x1] - s.row_a[x0]);
                let b = s.row_b[x0] + fx * (s.row_b[x1] - s.row_b[x0]);
                *o = a * gv + b;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn box_reference(src: &[f32], w: usize, h: usize, r: usize) -> Vec<f32> {
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let (mut s, mut n) = (0f64, 0f64);
                for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                    for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                        s += f64::from(src[yy * w + xx]);
                        n += 1.0;
                    }
                }
                out.push((s / n) as f32);
            }
        }
        out
    }

    proptest! {
        #[test]
        fn running_box_mean_matches_direct_sum(w in 1usize..25, h in 1usize..25, r in 0usize..30,
                                               data in prop::collection::vec(0f32..1.0, 1..600)) {
            let img: Vec<f32> = (0..w * h).map(|i| data[i % data.len()]).collect();
            let mut s = GuidedScratch::default();
            let mut out = vec![0.0; w * h];
            box_mean(&img, w, h, r, &mut s, &mut out);
            for (a, b) in out.iter().zip(box_reference(&img, w, h, r)) {
                prop_assert!((a - b).abs() < 1e-4, "{} vs {}", a, b);
            }
        }
    }

    #[test]
    fn the_rgb_guided_filter_equals_the_grey_one() {
        let (w, h) = (53, 29);
        let rgb: Vec<u8> = (0..3 * w * h).map(|i| ((i * 7919 + i / 97 * 31) % 256) as u8).collect();
        let guide: Vec<f32> =
            rgb.chunks_exact(3).map(|p| (f32::from(p[0]) + f32::from(p[1]) + f32::from(p[2])) / 765.0).collect();
        let p: Vec<f32> = (0..w * h).map(|i| ((i * 13) % 17) as f32 / 17.0).collect();
        let mut s = GuidedScratch::default();
        let (mut want, mut got) = (vec![0.0; w * h], vec![0.0; w * h]);
        for f in [1, 2, 4] {
            fast_guided_filter(&guide, &p, w, h, 8, 1e-3, f, &mut s, &mut want);
            fast_guided_filter_rgb(&rgb, &p, w, h, 8, 1e-3, f, (f32::MIN, f32::MAX), &mut s, &mut got);
            for (a, b) in got.iter().zip(&want) {
                assert!((a - b).abs() < 1e-3, "f {f}: {a} vs {b}");
            }
            fast_guided_filter_rgb(&rgb, &p, w, h, 8, 1e-3, f, (0.2, 0.7), &mut s, &mut got);
            assert!(got.iter().zip(&want).all(|(a, b)| (a - b.clamp(0.2, 0.7)).abs() < 1e-3));
        }
    }

    #[test]
    fn guided_filter_keeps_a_guide_edge_and_flattens_noise() {
        // Guide: a step edge. Input: the same step plus checkerboard noise.
        let (w, h) = (40, 20);
        let guide: Vec<f32> = (0..w * h).map(|i| if i % w < 20 { 0.2 } else { 0.8 }).collect();
        let p: Vec<f32> =
            guide.iter().enumerate().map(|(i, &g)| g + if (i % w + i / w) % 2 == 0 { 0.05 } else { -0.05 }).collect();
        let mut s = GuidedScratch::default();
        let mut q = vec![0.0; w * h];
        guided_filter(&guide, &p, w, h, 4, 1e-3, &mut s, &mut q);
        // Far from the edge, the noise is gone; the edge stays sharp.
        let at = |x: usize, y: usize| q[y * w + x];
        assert!((at(5, 10) - 0.2).abs() < 0.01 && (at(34, 10) - 0.8).abs() < 0.01);
        assert!(at(21, 10) - at(18, 10) > 0.5);
        // The fast (subsampled) filter agrees away from the edge.
        let mut qf = vec![0.0; w * h];
        fast_guided_filter(&guide, &p, w, h, 4, 1e-3, 2, &mut s, &mut qf);
        assert!((qf[10 * w + 5] - 0.2).abs() < 0.02 && (qf[10 * w + 34] - 0.8).abs() < 0.02);
        // A constant input comes out unchanged.
        let c = vec![0.6; w * h];
        guided_filter(&guide, &c, w, h, 4, 1e-3, &mut s, &mut q);
        assert!(q.iter().all(|v| (v - 0.6).abs() < 1e-5));
    }
}
