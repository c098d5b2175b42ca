//! Runs one stabilising warp of a seeded 1280×720 frame many times, for
//! CPU-time and instruction counts that a loaded machine does not inflate:
//!
//! ```text
//! cargo build --release -p rhvm-rades --example warp_cpu
//! perf stat -e task-clock,instructions:u target/release/examples/warp_cpu shear 200
//! perf stat -e task-clock,instructions:u target/release/examples/warp_cpu bilinear 200
//! perf stat -e task-clock,instructions:u target/release/examples/warp_cpu reference 10
//! perf stat -e task-clock,instructions:u target/release/examples/warp_cpu none 200   # set-up only
//! ```
//!
//! Subtract the `none` run and divide by the count.

use rhvm_core::{Horizon, RgbImage};
use rhvm_rades::{ShearWarper, stabilising_affine, warp_affine_into, warp_affine_reference};
use std::hint::black_box;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let which = args.next().unwrap_or_else(|| "shear".into());
    let n: usize = args.next().map_or(Ok(100), |s| s.parse())?;
    let mut s: u32 = 12345;
    let src = RgbImage::from_fn(1280, 720, |x, y| {
        s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        let v = (s >> 28) as u8;
        if y < 250 { image::Rgb([180 + v, 190 + v, 205 + v]) } else { image::Rgb([20 + v, 60 + (x % 7) as u8, 90 + v]) }
    });
    let a = stabilising_affine(&Horizon::new(240.0, 262.0, 1280)?, 180.0);
    let mut dst = RgbImage::new(1280, 720);
    let mut shear = ShearWarper::new();
    for _ in 0..n {
        match which.as_str() {
            "shear" => shear.warp_into(black_box(&src), &a, [128; 3], &mut dst)?,
            "bilinear" => warp_affine_into(black_box(&src), &a, [128; 3], &mut dst)?,
            "reference" => dst = warp_affine_reference(black_box(&src), &a, [128; 3])?,
            "none" => {}
            other => return Err(format!("unknown warp {other:?}: shear, bilinear, reference or none").into()),
        }
        black_box(&dst);
    }
    Ok(())
}
