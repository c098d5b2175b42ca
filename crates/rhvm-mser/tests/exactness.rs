//! The fast paths against the brute-force references, on random small images.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use proptest::prelude::*;
use rhvm_core::{Gray16Image, GrayImage};
use rhvm_mser::{AreaFilter, ComponentTree, Mser, MserParams, MserPolarity, Polarity, RegionFeatures, reference};

fn params_strategy() -> impl Strategy<Value = MserParams> {
    (1u32..5, 1u32..6, 0u32..80, 0.0f64..1.5, 0.0f64..0.9).prop_map(|(delta, min_area, extra, mv, md)| MserParams {
        delta,
        min_area,
        max_area: min_area + extra,
        max_variation: mv,
        min_diversity: md,
        polarity: MserPolarity::Bright,
    })
}

fn image_strategy(levels: u32) -> impl Strategy<Value = (u32, u32, Vec<u32>)> {
    (1u32..11, 1u32..11)
        .prop_flat_map(move |(w, h)| (Just(w), Just(h), proptest::collection::vec(0..levels, (w * h) as usize)))
}

/// Features computed directly from a pixel list.
fn check_features(f: &RegionFeatures, pixels: &[[u32; 2]], grey: impl Fn(u32, u32) -> u32) {
    let n = pixels.len() as f64;
    assert_eq!(f.area as usize, pixels.len());
    let xs = pixels.iter().map(|p| p[0]);
    let ys = pixels.iter().map(|p| p[1]);
    let (x0, x1) = (xs.clone().min().unwrap(), xs.max().unwrap());
    let (y0, y1) = (ys.clone().min().unwrap(), ys.max().unwrap());
    assert_eq!((f.bbox.x, f.bbox.y, f.bbox.width, f.bbox.height), (x0, y0, x1 - x0 + 1, y1 - y0 + 1));
    let cx = pixels.iter().map(|p| f64::from(p[0])).sum::<f64>() / n;
    let cy = pixels.iter().map(|p| f64::from(p[1])).sum::<f64>() / n;
    assert!((f.centroid[0] - cx).abs() < 1e-9 && (f.centroid[1] - cy).abs() < 1e-9);
    let g: Vec<u32> = pixels.iter().map(|p| grey(p[0], p[1])).collect();
    assert_eq!(f.min, *g.iter().min().unwrap());
    assert_eq!(f.max, *g.iter().max().unwrap());
    let mean = g.iter().map(|&v| f64::from(v)).sum::<f64>() / n;
    assert!((f.mean - mean).abs() < 1e-9, "{} vs {}", f.mean, mean);
    let cxx = pixels.iter().map(|p| (f64::from(p[0]) - cx).powi(2)).sum::<f64>() / n;
    let cxy = pixels.iter().map(|p| (f64::from(p[0]) - cx) * (f64::from(p[1]) - cy)).sum::<f64>() / n;
    let cyy = pixels.iter().map(|p| (f64::from(p[1]) - cy).powi(2)).sum::<f64>() / n;
    for (a, b) in f.covariance.iter().zip([cxx, cxy, cyy]) {
        assert!((a - b).abs() < 1e-9, "covariance {:?} vs {:?}", f.covariance, [cxx, cxy, cyy]);
    }
    // the ellipse has the covariance's eigenvalues
    let e = f.ellipse;
    let (l1, l2) = ((e.semi_major / 2.0).powi(2), (e.semi_minor / 2.0).powi(2));
    assert!((l1 + l2 - (cxx + cyy)).abs() < 1e-9);
    assert!((l1 * l2 - (cxx * cyy - cxy * cxy)).abs() < 1e-6);
}

fn compare_mser<P: rhvm_mser::Pixel>(
    img: &image::ImageBuffer<image::Luma<P>, Vec<P>>,
    params: MserParams,
    pol: Polarity,
) -> usize {
    let p = MserParams {
        polarity: if pol == Polarity::Bright { MserPolarity::Bright } else { MserPolarity::Dark },
        ..params
    };
    let mut mser = Mser::new(p).unwrap();
    let regions = mser.detect(img).unwrap();
    let mut fast: Vec<(u32, Vec<[u32; 2]>, f32)> = Vec::new();
    for r in &regions {
        let mut px = mser.pixels(r).unwrap();
        px.sort_unstable_by_key(|q| (q[1], q[0]));
        check_features(&r.features, &px, |x, y| img.get_pixel(x, y).0[0].grey());
        fast.push((r.features.level, px, r.features.variation.unwrap() as f32));
    }
    let refr = reference::mser(img.as_raw(), img.width(), img.height(), &p, pol).unwrap();
    let mut slow: Vec<(u32, Vec<[u32; 2]>, f32)> = refr.into_iter().map(|r| (r.level, r.pixels, r.variation)).collect();
    fast.sort_by(|a, b| a.1.cmp(&b.1).then(a.0.cmp(&b.0)));
    slow.sort_by(|a, b| a.1.cmp(&b.1).then(a.0.cmp(&b.0)));
    assert_eq!(fast, slow);
    fast.len()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn mser_u8_equals_brute_force((w, h, v) in image_strategy(12), params in params_strategy(), dark in any::<bool>()) {
        let img = GrayImage::from_raw(w, h, v.iter().map(|&x| (x * 20) as u8).collect()).unwrap();
        compare_mser(&img, params, if dark { Polarity::Dark } else { Polarity::Bright });
    }

    #[test]
    fn mser_u8_full_range_equals_brute_force((w, h, v) in image_strategy(256), params in params_strategy(), dark in any::<bool>()) {
        let img = GrayImage::from_raw(w, h, v.iter().map(|&x| x as u8).collect()).unwrap();
        let p = MserParams { delta: params.delta * 10, ..params };
        compare_mser(&img, p, if dark { Polarity::Dark } else { Polarity::Bright });
    }

    #[test]
    fn mser_u16_equals_brute_force((w, h, v) in image_strategy(65536), params in params_strategy(), dark in any::<bool>()) {
        let img = Gray16Image::from_raw(w, h, v.iter().map(|&x| x as u16).collect()).unwrap();
        let p = MserParams { delta: params.delta * 3000, ..params };
        compare_mser(&img, p, if dark { Polarity::Dark } else { Polarity::Bright });
    }

    #[test]
    fn area_open_close_equal_brute_force((w, h, v) in image_strategy(10), lambda in 1u32..30) {
        let img = GrayImage::from_raw(w, h, v.iter().map(|&x| (x * 25) as u8).collect()).unwrap();
        let mut f = AreaFilter::new();
        let open = f.open(&img, lambda).unwrap();
        let close = f.close(&img, lambda).unwrap();
        prop_assert_eq!(open.as_raw(), &reference::area_filter(img.as_raw(), w, h, lambda, Polarity::Bright).unwrap());
        prop_assert_eq!(close.as_raw(), &reference::area_filter(img.as_raw(), w, h, lambda, Polarity::Dark).unwrap());
        // closing then opening equals the two references in sequence
        let mut co = GrayImage::new(w, h);
        f.close_open_into(&img, lambda, lambda, &mut co).unwrap();
        let c = reference::area_filter(img.as_raw(), w, h, lambda, Polarity::Dark).unwrap();
        prop_assert_eq!(co.as_raw(), &reference::area_filter(&c, w, h, lambda, Polarity::Bright).unwrap());
        // an increasing user criterion equals the area filter
        let mut tree = ComponentTree::new();
        tree.build(&img, Polarity::Bright).unwrap();
        let mut out = vec![0u8; (w * h) as usize];
        tree.filter_into(|t, n| t.area(n) >= lambda, &mut out).unwrap();
        prop_assert_eq!(&out, open.as_raw());
    }

    #[test]
    fn area_open_u16_equals_brute_force((w, h, v) in image_strategy(65536), lambda in 1u32..30) {
        let img = Gray16Image::from_raw(w, h, v.iter().map(|&x| x as u16).collect()).unwrap();
        let mut f = AreaFilter::new();
        let open = f.open(&img, lambda).unwrap();
        let close = f.close(&img, lambda).unwrap();
        prop_assert_eq!(open.as_raw(), &reference::area_filter(img.as_raw(), w, h, lambda, Polarity::Bright).unwrap());
        prop_assert_eq!(close.as_raw(), &reference::area_filter(img.as_raw(), w, h, lambda, Polarity::Dark).unwrap());
    }

    #[test]
    fn tree_nodes_are_the_level_set_components((w, h, v) in image_strategy(6), dark in any::<bool>()) {
        // every node's pixel set is the connected component of its level set
        // that holds its pixels, and the parent strictly contains it
        let img = GrayImage::from_raw(w, h, v.iter().map(|&x| (x * 40) as u8).collect()).unwrap();
        let pol = if dark { Polarity::Dark } else { Polarity::Bright };
        let mut tree = ComponentTree::new();
        tree.build(&img, pol).unwrap();
        let ids: Vec<_> = tree.bottom_up().collect();
        prop_assert_eq!(ids.len(), tree.len());
        let root = tree.root();
        prop_assert_eq!(tree.area(root), w * h);
        for n in ids {
            let px = tree.pixels(n).unwrap();
            prop_assert_eq!(px.len() as u32, tree.area(n));
            let lev = tree.level(n);
            let inside = |g: u32| if dark { g <= lev } else { g >= lev };
            prop_assert!(px.iter().all(|p| inside(u32::from(img.get_pixel(p[0], p[1]).0[0]))));
            prop_assert!(px.iter().any(|p| u32::from(img.get_pixel(p[0], p[1]).0[0]) == lev));
            if let Some(p) = tree.parent(n) {
                prop_assert!(tree.area(p) > tree.area(n));
                let ordered = if dark { tree.level(p) > lev } else { tree.level(p) < lev };
                prop_assert!(ordered);
            }
            for p in &px {
                let own = tree.node_of_pixel(p[0], p[1]).unwrap();
                prop_assert!(tree.area(own) <= tree.area(n));
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// The detector's trees are built without moments (features summed over
    /// the pixels on demand): same nodes, same features as a full build.
    #[test]
    fn on_demand_features_equal_accumulated((w, h, v) in image_strategy(9), dark in any::<bool>()) {
        let img = GrayImage::from_raw(w, h, v.iter().map(|&x| (x * 31) as u8).collect()).unwrap();
        let pol = if dark { Polarity::Dark } else { Polarity::Bright };
        let mp = if dark { MserPolarity::Dark } else { MserPolarity::Bright };
        let mut mser = Mser::new(MserParams { min_area: 1, max_area: 200, max_variation: 10.0, polarity: mp, ..MserParams::default() }).unwrap();
        let regions = mser.detect(&img).unwrap();
        let mut full = ComponentTree::new();
        full.build(&img, pol).unwrap();
        full.compute_variation(5);
        let lazy = mser.tree(pol);
        prop_assert_eq!(lazy.len(), full.len());
        for n in full.bottom_up() {
            prop_assert_eq!(lazy.features(n), full.features(n));
            prop_assert_eq!(lazy.bbox(n), full.bbox(n));
        }
        for r in &regions {
            prop_assert_eq!(r.features, full.features(r.node));
        }
    }
}

/// The comparisons above are not vacuous: on random images the detector
/// finds many regions, of both polarities and with nested candidates.
#[test]
fn random_images_give_many_regions() {
    use rand::{RngExt, SeedableRng};
    let mut rng = rand::rngs::StdRng::seed_from_u64(7);
    let mut total = 0;
    let mut images_with_regions = 0;
    for _ in 0..200 {
        let (w, h) = (rng.random_range(4..11u32), rng.random_range(4..11u32));
        let v: Vec<u8> = (0..w * h).map(|_| rng.random_range(0..8u8) * 30).collect();
        let img = GrayImage::from_raw(w, h, v).unwrap();
        let p = MserParams {
            delta: 2,
            min_area: 1,
            max_area: 60,
            max_variation: 1.0,
            min_diversity: 0.1,
            ..MserParams::default()
        };
        let n = compare_mser(&img, p, Polarity::Bright) + compare_mser(&img, p, Polarity::Dark);
        total += n;
        images_with_regions += usize::from(n > 0);
    }
    assert!(total > 400, "{total}");
    assert!(images_with_regions > 150, "{images_with_regions}");
}
