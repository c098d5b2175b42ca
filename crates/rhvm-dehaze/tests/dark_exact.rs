//! The fast dark channel equals the O(r²) reference exactly: every radius
//! from 0 to beyond the image, odd sizes, 1×1 and 0×0, all input types and
//! ROI bands.

use proptest::prelude::*;
use rhvm_core::{GrayF32Image, GrayImage, RgbImage};
use rhvm_dehaze::{DarkChannel, Patch, PatchShape, reference};

fn rgb(w: u32, h: u32, data: &[u8]) -> RgbImage {
    RgbImage::from_fn(w, h, |x, y| {
        let i = 3 * (y * w + x) as usize;
        image::Rgb([data[i % data.len()], data[(i + 1) % data.len()], data[(i + 2) % data.len()]])
    })
}

fn shape() -> impl Strategy<Value = PatchShape> {
    prop_oneof![Just(PatchShape::Disc), Just(PatchShape::Square), Just(PatchShape::Cross)]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn rgb_fast_equals_reference(w in 0u32..24, h in 0u32..24, r in 0u32..40, shape in shape(),
                                 data in prop::collection::vec(any::<u8>(), 1..2000)) {
        let img = rgb(w, h, &data);
        let patch = Patch::try_new(shape, i64::from(r)).unwrap();
        let mut ws = DarkChannel::new();
        let mut fast = GrayImage::new(0, 0);
        ws.rgb_into(&img, patch, &mut fast);
        prop_assert_eq!(fast, reference::dark_channel_rgb(&img, patch));
    }

    #[test]
    fn bands_equal_rows_of_the_full_image(w in 1u32..20, h in 1u32..20, r in 0u32..25, shape in shape(),
                                         a in 0u32..20, b in 0u32..20,
                                         data in prop::collection::vec(any::<u8>(), 1..1200)) {
        let (a, b) = (a.min(h), b.min(h));
        let (y0, y1) = (a.min(b), a.max(b));
        let img = rgb(w, h, &data);
        let patch = Patch::try_new(shape, i64::from(r)).unwrap();
        let full = reference::dark_channel_rgb(&img, patch);
        let mut ws = DarkChannel::new();
        let mut band = GrayImage::new(3, 3);
        ws.rgb_rows_into(&img, patch, y0..y1, &mut band).unwrap();
        prop_assert_eq!(band.dimensions(), (w, y1 - y0));
        for y in y0..y1 {
            for x in 0..w {
                prop_assert_eq!(band.get_pixel(x, y - y0), full.get_pixel(x, y));
            }
        }
        let grey = GrayImage::from_fn(w, h, |x, y| image::Luma([img.get_pixel(x, y).0[1]]));
        let gfull = reference::dark_channel_gray(&grey, patch);
        ws.gray_rows_into(&grey, patch, y0..y1, &mut band).unwrap();
        for y in y0..y1 {
            for x in 0..w {
                prop_assert_eq!(band.get_pixel(x, y - y0), gfull.get_pixel(x, y));
            }
        }
    }

    #[test]
    fn gray_and_f32_fast_equal_reference(w in 0u32..21, h in 0u32..21, r in 0u32..26, shape in shape(),
                                          data in prop::collection::vec(any::<u8>(), 1..500)) {
        let g = GrayImage::from_fn(w, h, |x, y| image::Luma([data[((y * w + x) as usize) % data.len()]]));
        let f = GrayF32Image::from_fn(w, h, |x, y| image::Luma([f32::from(g.get_pixel(x, y).0[0]) * 0.37 - 20.0]));
        let patch = Patch::try_new(shape, i64::from(r)).unwrap();
        let mut ws = DarkChannel::new();
        let mut gd = GrayImage::new(0, 0);
        ws.gray_into(&g, patch, &mut gd);
        prop_assert_eq!(gd, reference::dark_channel_gray(&g, patch));
        let mut fd = GrayF32Image::new(0, 0);
        ws.f32_into(&f, patch, &mut fd).unwrap();
        prop_assert_eq!(fd, reference::dark_channel_f32(&f, patch).unwrap());
    }
}

#[test]
fn wide_rows_take_every_gather_block_and_the_ring_buffer() {
    // 203 px wide (25 eight-pixel SWAR blocks + a tail of 3), 41 rows: the
    // ring of channel minima wraps many times; full frame and bands.
    let img = RgbImage::from_fn(203, 41, |x, y| {
        let v = (x * 73 + y * 151 + (x ^ y) * 29) % 253;
        image::Rgb([(v * 5 % 256) as u8, v as u8, ((v * 11 + 7) % 256) as u8])
    });
    let mut ws = DarkChannel::new();
    let (mut d, mut band) = (GrayImage::new(0, 0), GrayImage::new(0, 0));
    for r in [0, 1, 2, 5, 7, 12, 30, 60] {
        for patch in [Patch::disc(r), Patch::square(r), Patch::cross(r)] {
            let full = reference::dark_channel_rgb(&img, patch);
            ws.rgb_into(&img, patch, &mut d);
            assert_eq!(d, full, "{patch:?}");
            ws.rgb_rows_into(&img, patch, 9..23, &mut band).unwrap();
            assert!((0..14).all(|y| (0..203).all(|x| band.get_pixel(x, y) == full.get_pixel(x, y + 9))), "{patch:?}");
        }
    }
}

#[test]
fn every_radius_on_a_fixed_odd_image() {
    // 13×7, radii 0..=20 (beyond both sides), both shapes, one reused workspace.
    let img = RgbImage::from_fn(13, 7, |x, y| {
        let v = (x * 37 + y * 91 + x * y * 13) % 251;
        image::Rgb([v as u8, (v * 7 % 256) as u8, (255 - v) as u8])
    });
    let mut ws = DarkChannel::new();
    let mut d = GrayImage::new(0, 0);
    for r in 0..=20 {
        for patch in [Patch::disc(r), Patch::square(r), Patch::try_new(PatchShape::Cross, i64::from(r)).unwrap()] {
            ws.rgb_into(&img, patch, &mut d);
            assert_eq!(d, reference::dark_channel_rgb(&img, patch), "{patch:?}");
        }
    }
}

#[test]
fn tiny_and_empty_images() {
    let mut ws = DarkChannel::new();
    let mut d = GrayImage::new(5, 5);
    for (w, h) in [(0, 0), (0, 5), (5, 0), (1, 1), (1, 9), (9, 1)] {
        let img = RgbImage::from_fn(w, h, |x, y| image::Rgb([(x * 10) as u8, 200, (y * 20) as u8]));
        for r in [0, 1, 7, u32::MAX] {
            for patch in [Patch::disc(r), Patch::square(r)] {
                ws.rgb_into(&img, patch, &mut d);
                assert_eq!(d.dimensions(), (w, h));
                assert_eq!(d, reference::dark_channel_rgb(&img, patch));
            }
        }
    }
}

#[test]
fn bad_inputs_are_typed_errors() {
    let img = RgbImage::new(4, 4);
    let mut ws = DarkChannel::new();
    let mut d = GrayImage::new(0, 0);
    assert!(matches!(
        ws.rgb_rows_into(&img, Patch::default(), 2..5, &mut d),
        Err(rhvm_dehaze::DehazeError::RowsOutOfRange { .. })
    ));
    #[allow(clippy::reversed_empty_ranges)]
    let rev = 3..1;
    assert!(ws.rgb_rows_into(&img, Patch::default(), rev, &mut d).is_err());
    let mut f = GrayF32Image::new(3, 3);
    f.put_pixel(1, 2, image::Luma([f32::NAN]));
    let mut fd = GrayF32Image::new(0, 0);
    assert!(matches!(
        ws.f32_into(&f, Patch::default(), &mut fd),
        Err(rhvm_dehaze::DehazeError::NonFinite { x: 1, y: 2, .. })
    ));
    assert!(Patch::try_new(PatchShape::Disc, -3).is_err());
    assert!(Patch::try_new(PatchShape::Disc, 1 << 40).is_err());
}

#[test]
fn disc_area_and_membership() {
    // The radius-7 disc has 149 pixels (Gauss circle problem, N(7) = 149).
    assert_eq!(Patch::disc(7).area(), 149);
    assert_eq!(Patch::square(7).area(), 225);
    assert_eq!(Patch::disc(0).area(), 1);
    assert_eq!(Patch::disc(1).area(), 5);
}

#[test]
fn large_squares_take_the_vhgw_path_and_stay_exact() {
    let img = RgbImage::from_fn(70, 61, |x, y| {
        let v = (x * 131 + y * 71 + (x ^ y) * 17) % 256;
        image::Rgb([v as u8, (v * 3 % 256) as u8, (v * 5 % 256) as u8])
    });
    let mut ws = DarkChannel::new();
    let mut d = GrayImage::new(0, 0);
    for r in [25, 26, 33, 40, 80] {
        ws.rgb_into(&img, Patch::square(r), &mut d);
        assert_eq!(d, reference::dark_channel_rgb(&img, Patch::square(r)), "r = {r}");
        ws.rgb_rows_into(&img, Patch::square(r), 20..45, &mut d).unwrap();
        let full = reference::dark_channel_rgb(&img, Patch::square(r));
        assert!((20..45).all(|y| (0..70).all(|x| d.get_pixel(x, y - 20) == full.get_pixel(x, y))));
    }
}
