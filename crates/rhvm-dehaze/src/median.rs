//! Constant-time median filter of 8-bit images over a square window
//! (Perreault & Hébert, "Median filtering in constant time", IEEE TIP 2007):
//! one 16-bin coarse and one 256-bin fine histogram per column, a kernel
//! histogram updated by adding and removing whole column histograms, and
//! fine kernel bins brought up to date lazily, only for the coarse bin that
//! holds the median. The fine column histograms are stored coarse bin
//! first (`[bin][column][16]`), so that the lazy updates read consecutive
//! memory. The window is clipped to the image, and the median of
//! `n` samples is the lower one (rank `(n − 1) / 2`).

/// Scratch space of the median filter.
#[derive(Debug, Clone, Default)]
pub(crate) struct MedianScratch {
    col_c: Vec<u16>,
    col_f: Vec<u16>,
}

/// A kernel-histogram counter: `u16` while the window has at most 65535
/// pixels (radius ≤ 127), so that the 16-bin updates are two SIMD adds.
trait Count: Copy + Default + std::ops::AddAssign + std::ops::SubAssign + Into<u32> {
    fn of(c: u16) -> Self;
}

impl Count for u16 {
    #[inline(always)]
    fn of(c: u16) -> Self {
        c
    }
}

impl Count for u32 {
    #[inline(always)]
    fn of(c: u16) -> Self {
        u32::from(c)
    }
}

#[inline(always)]
fn add16<C: Count>(acc: &mut [C; 16], col: &[u16]) {
    if let Some(col) = col.first_chunk::<16>() {
        for i in 0..16 {
            acc[i] += C::of(col[i]);
        }
    }
}

#[inline(always)]
fn sub16<C: Count>(acc: &mut [C; 16], col: &[u16]) {
    if let Some(col) = col.first_chunk::<16>() {
        for i in 0..16 {
            acc[i] -= C::of(col[i]);
        }
    }
}

/// Median of `src` (`w × h`, row-major) over the square of radius `r`,
/// clipped to the image, into `dst`.
pub(crate) fn median_square_u8(src: &[u8], w: usize, h: usize, r: usize, s: &mut MedianScratch, dst: &mut [u8]) {
    if w == 0 || h == 0 {
        return;
    }
    let r = r.min(w.max(h));
    if r <= SMALL_RADIUS {
        median_small(src, w, h, r, dst);
    } else if r <= 127 {
        median_impl::<u16>(src, w, h, r, s, dst);
    } else {
        median_impl::<u32>(src, w, h, r, s, dst);
    }
}

/// Up to this radius (windows of at most 5 × 5) the median is selected by
/// [`median_small`] instead of the histograms: for so few samples a
/// branch-free selection vectorised over neighbouring pixels is several
/// times faster (OpenCV's `medianBlur` likewise uses sorting networks for
/// apertures up to 5 and the Perreault–Hébert histograms beyond).
const SMALL_RADIUS: usize = 2;

/// Pixels selected at once by [`median_small`] (the SIMD lanes).
const LANES: usize = 32;

/// The rank-`k` sample of `samples`, bit by bit from the top: the largest
/// `v` with `#{s < v} ≤ k`.
#[inline(always)]
fn select_bitwise(samples: impl Iterator<Item = u8> + Clone, k: usize) -> u8 {
    let mut v = 0u8;
    for bit in (0..8).rev() {
        let c = v | (1 << bit);
        if samples.clone().filter(|&s| s < c).count() <= k {
            v = c;
        }
    }
    v
}

/// The median over a square of radius `r ≤ SMALL_RADIUS`, clipped to the
/// image. Interior pixels, [`LANES`] at a time: the median is built bit by
/// bit from the top (the largest `v` with fewer than `rank + 1` samples
/// below `v`), each step counting the window's samples below the candidate
/// with element-wise compares that the compiler vectorises; 8 steps of
/// `(2r + 1)²` compares, no branch per pixel. Pixels whose window is clipped
/// by the border take the same selection, one at a time.
fn median_small(src: &[u8], w: usize, h: usize, r: usize, dst: &mut [u8]) {
    let side = 2 * r + 1;
    for (y, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
        let (y0, y1) = (y.saturating_sub(r), (y + r).min(h - 1));
        let clipped = |x: usize| {
            let (x0, x1) = (x.saturating_sub(r), (x + r).min(w - 1));
            let n = (y1 - y0 + 1) * (x1 - x0 + 1);
            let samples = (y0..=y1).flat_map(move |yy| src[yy * w + x0..=yy * w + x1].iter().copied());
            select_bitwise(samples, (n - 1) / 2)
        };
        let interior_rows = y >= r && y + r < h;
        if !interior_rows || w < 2 * r + LANES {
            for (x, o) in out.iter_mut().enumerate() {
                *o = clipped(x);
            }
            continue;
        }
        let rank = ((side * side - 1) / 2) as u8;
        // Interior columns [r, w − r) in blocks of LANES full windows (the
        // last block is moved left to end at w − r, recomputing a few).
        let mut x = r;
        while x < w - r {
            let x_start = x.min(w - r - LANES);
            let mut v = [0u8; LANES];
            for bit in (0..8).rev() {
                let c: [u8; LANES] = std::array::from_fn(|l| v[l] | (1 << bit));
                let mut cnt = [0u8; LANES];
                for row in src[y0 * w..(y1 + 1) * w].chunks_exact(w) {
                    for dx in 0..side {
                        let Some(seg) = row[x_start - r + dx..].first_chunk::<LANES>() else { continue };
                        for l in 0..LANES {
                            cnt[l] += u8::from(seg[l] < c[l]);
                        }
                    }
                }
                for l in 0..LANES {
                    if cnt[l] <= rank {
                        v[l] = c[l];
                    }
                }
            }
            out[x_start..x_start + LANES].copy_from_slice(&v);
            x = x_start + LANES;
        }
        for x in (0..r).chain(w - r..w) {
            out[x] = clipped(x);
        }
    }
}

fn median_impl<C: Count>(src: &[u8], w: usize, h: usize, r: usize, s: &mut MedianScratch, dst: &mut [u8]) {
    s.col_c.clear();
    s.col_c.resize(16 * w, 0);
    s.col_f.clear();
    s.col_f.resize(256 * w, 0);
    let add_row = |s: &mut MedianScratch, y: usize| {
        for (x, &v) in src[y * w..(y + 1) * w].iter().enumerate() {
            s.col_c[16 * x + usize::from(v >> 4)] += 1;
            s.col_f[(usize::from(v >> 4) * w + x) * 16 + usize::from(v & 15)] += 1;
        }
    };
    let sub_row = |s: &mut MedianScratch, y: usize| {
        for (x, &v) in src[y * w..(y + 1) * w].iter().enumerate() {
            s.col_c[16 * x + usize::from(v >> 4)] -= 1;
            s.col_f[(usize::from(v >> 4) * w + x) * 16 + usize::from(v & 15)] -= 1;
        }
    };
    for y in 0..=r.min(h - 1) {
        add_row(s, y);
    }
    for (y, out) in dst.chunks_exact_mut(w).enumerate().take(h) {
        if y > 0 {
            if y + r < h {
                add_row(s, y + r);
            }
            if y > r {
                sub_row(s, y - r - 1);
            }
        }
        let nrows = (y + r).min(h - 1) - y.saturating_sub(r) + 1;
        let mut hc = [C::default(); 16];
        let mut hf = [[C::default(); 16]; 16];
        let mut last = [usize::MAX; 16];
        for x in 0..=r.min(w - 1) {
            add16(&mut hc, &s.col_c[16 * x..16 * x + 16]);
        }
        for (x, o) in out.iter_mut().enumerate() {
            if x > 0 {
                if x + r < w {
                    add16(&mut hc, &s.col_c[16 * (x + r)..16 * (x + r) + 16]);
                }
                if x > r {
                    sub16(&mut hc, &s.col_c[16 * (x - r - 1)..16 * (x - r - 1) + 16]);
                }
            }
            let (lo, hi) = (x.saturating_sub(r), (x + r).min(w - 1));
            let ncols = hi - lo + 1;
            let rank = (nrows * ncols - 1) as u32 / 2;
            let mut acc = 0u32;
            let mut b = 0usize;
            while b < 15 && acc + hc[b].into() <= rank {
                acc += hc[b].into();
                b += 1;
            }
            // Bring the fine histogram of coarse bin b up to column x.
            let fine = &mut hf[b];
            if last[b] == usize::MAX || x - last[b] >= ncols {
                *fine = [C::default(); 16];
                for col in s.col_f[(b * w + lo) * 16..(b * w + hi + 1) * 16].chunks_exact(16) {
                    add16(fine, col);
                }
            } else {
                for xi in last[b] + 1..=x {
                    if xi + r < w {
                        let c = b * w + xi + r;
                        add16(fine, &s.col_f[16 * c..16 * c + 16]);
                    }
                    if xi > r {
                        let c = b * w + xi - r - 1;
                        sub16(fine, &s.col_f[16 * c..16 * c + 16]);
                    }
                }
            }
            last[b] = x;
            let mut f = 0usize;
            while f < 15 && acc + fine[f].into() <= rank {
                acc += fine[f].into();
                f += 1;
            }
            *o = (16 * b + f) as u8;
        }
    }
}

#[cfg(test)]
/// The plain definition: sort the clipped window and take rank `(n − 1) / 2`.
pub(crate) fn median_square_reference(src: &[u8], w: usize, h: usize, r: usize) -> Vec<u8> {
    let mut out = Vec::with_capacity(w * h);
    let mut buf = Vec::new();
    for y in 0..h {
        for x in 0..w {
            buf.clear();
            for yy in y.saturating_sub(r)..=(y + r).min(h - 1) {
                for xx in x.saturating_sub(r)..=(x + r).min(w - 1) {
                    buf.push(src[yy * w + xx]);
                }
            }
            buf.sort_unstable();
            out.push(buf[(buf.len() - 1) / 2]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(200))]
        #[test]
        fn constant_time_median_equals_sorting(w in 1usize..30, h in 1usize..30, r in 0usize..35,
                                               data in prop::collection::vec(any::<u8>(), 1..900),
                                               narrow in any::<bool>()) {
            // `narrow` squeezes the values into a few coarse bins (many ties).
            let img: Vec<u8> = (0..w * h).map(|i| {
                let v = data[i % data.len()];
                if narrow { 120 + v % 20 } else { v }
            }).collect();
            let mut s = MedianScratch::default();
            let mut out = vec![0; w * h];
            median_square_u8(&img, w, h, r, &mut s, &mut out);
            prop_assert_eq!(out, median_square_reference(&img, w, h, r));
        }
    }

    #[test]
    fn a_big_window_on_a_wide_image() {
        let (w, h) = (300, 40);
        let img: Vec<u8> = (0..w * h).map(|i| ((i * 7919) % 251) as u8).collect();
        let mut s = MedianScratch::default();
        let mut out = vec![0; w * h];
        for r in [0, 1, 2, 3, 7, 19, 150] {
            median_square_u8(&img, w, h, r, &mut s, &mut out);
            assert_eq!(out, median_square_reference(&img, w, h, r), "r = {r}");
        }
    }
}
