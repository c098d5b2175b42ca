//! Per-frame cost of the RADES part of the pipeline on 1280×720: posing the
//! camera from the horizon, the zone and ring polylines, the overlay, and the
//! stabilising warp: the three-shear warp the monitor uses, the fixed-point
//! bilinear warp, and the scalar `f64` reference warp as the baseline.

#![allow(clippy::unwrap_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Point2;
use rhvm_core::{CameraIntrinsics, FovKind, Horizon, RgbImage};
use rhvm_rades::*;
use std::hint::black_box;

fn frame() -> RgbImage {
    // A seeded, textured sea-and-sky frame.
    let mut s: u32 = 12345;
    RgbImage::from_fn(1280, 720, |x, y| {
        s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let n = (s >> 28) as u8;
        if y < 250 { image::Rgb([180 + n, 190 + n, 205 + n]) } else { image::Rgb([20 + n, 60 + (x % 7) as u8, 90 + n]) }
    })
}

struct Frame {
    camera: Camera,
    zone: MitigationZone,
    overlay: Overlay,
    zone_pl: Polyline,
    rings: Vec<Ring>,
    marks: Vec<Mark>,
    warped: RgbImage,
    warper: ShearWarper,
}

impl Frame {
    fn run(&mut self, src: &RgbImage, horizon: &Horizon) -> Result<(), RadesError> {
        let pose = self.camera.posed(horizon)?;
        zone_polyline_into(&pose, &self.zone, 360, &mut self.zone_pl);
        range_rings_into(&pose, &[250.0, 500.0, 1000.0, 2000.0], 360, &mut self.rings)?;
        self.marks.clear();
        let buoy = pose.pixel_from_sea(400.0, 0.03)?;
        let sp = pose.sea_from_pixel(buoy)?;
        self.marks.push(Mark {
            pixel: buoy,
            label: format_range(sp.range_m),
            inside_zone: self.zone.contains(sp.range_m, sp.bearing),
        });
        let a = stabilising_affine(horizon, 180.0);
        self.warper.warp_into(src, &a, [128, 128, 128], &mut self.warped)?;
        self.zone_pl.map_in_place(|p| a.apply(p));
        for r in &mut self.rings {
            r.polyline.map_in_place(|p| a.apply(p));
            r.label_at = r.label_at.map(|p| a.apply(p));
        }
        for m in &mut self.marks {
            m.pixel = a.apply(m.pixel);
        }
        let h = a.map_horizon(horizon)?;
        let scene = Scene {
            horizon: Some(h),
            zone: Some(&self.zone_pl),
            rings: &self.rings,
            marks: &self.marks,
            banner: Some("frame 000123"),
        };
        self.overlay.draw(&mut self.warped, &scene);
        Ok(())
    }
}

fn bench(c: &mut Criterion) {
    let src = frame();
    let horizon = Horizon::new(240.0, 262.0, 1280).unwrap();
    let k = CameraIntrinsics::from_fov(1280, 720, 20f64.to_radians(), FovKind::Diagonal).unwrap();
    let camera = Camera::Perspective(PerspectiveCamera::new(k, SeaGeometry::new(27.0).unwrap()).unwrap());
    let mut f = Frame {
        camera,
        zone: MitigationZone::new(500.0, 625.0, 0.0).unwrap(),
        overlay: Overlay::new(OverlayStyle::default()).unwrap(),
        zone_pl: Polyline::new(),
        rings: Vec::new(),
        marks: Vec::new(),
        warped: RgbImage::new(1280, 720),
        warper: ShearWarper::new(),
    };
    let mut g = c.benchmark_group("rades_1280x720");
    g.bench_function("frame_total", |b| b.iter(|| f.run(black_box(&src), black_box(&horizon)).unwrap()));
    let pose = camera.posed(&horizon).unwrap();
    g.bench_function("pose_and_range", |b| {
        b.iter(|| {
            let p = camera.posed(black_box(&horizon)).unwrap();
            p.sea_from_pixel(black_box(Point2::new(700.0, 400.0))).unwrap()
        });
    });
    let zone = MitigationZone::new(500.0, 625.0, 0.0).unwrap();
    let mut pl = Polyline::new();
    g.bench_function("zone_polyline_360", |b| b.iter(|| zone_polyline_into(&pose, black_box(&zone), 360, &mut pl)));
    let a = stabilising_affine(&horizon, 180.0);
    let mut dst = RgbImage::new(1280, 720);
    g.bench_function("warp_fast", |b| {
        b.iter(|| warp_affine_into(black_box(&src), &a, [128, 128, 128], &mut dst).unwrap());
    });
    let mut shear = ShearWarper::new();
    g.bench_function("warp_shear", |b| {
        b.iter(|| shear.warp_into(black_box(&src), &a, [128, 128, 128], &mut dst).unwrap());
    });
    g.sample_size(10);
    g.bench_function("warp_reference_baseline", |b| {
        b.iter(|| warp_affine_reference(black_box(&src), &a, [128, 128, 128]).unwrap());
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
