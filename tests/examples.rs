//! The `range`, `monitor` and `horizon` examples, run as programs: their
//! outputs, their exit codes and their handling of bad input.
//!
//! `cargo test` builds every example before it runs the tests; the example
//! binaries sit in `target/<profile>/examples/`, next to this test's
//! `deps/` folder.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn example(name: &str) -> Option<PathBuf> {
    let exe = std::env::current_exe().ok()?;
    let profile_dir = exe.parent()?.parent()?;
    let p = profile_dir.join("examples").join(format!("{name}{}", std::env::consts::EXE_SUFFIX));
    p.exists().then_some(p)
}

/// Runs an example, or skips the test (with a note) when it was not built,
/// as under `cargo test --test examples` without the examples.
fn run(name: &str, args: &[&str]) -> Option<Output> {
    let Some(bin) = example(name) else {
        eprintln!("example {name} not built: skipped (run `cargo test --workspace`)");
        return None;
    };
    Some(Command::new(bin).args(args).output().expect("the example starts"))
}

fn json(out: &Output) -> serde_json::Value {
    assert!(out.status.success(), "exit {:?}: {}", out.status, String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn temp_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("rhvm-examples-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn range_reproduces_the_thesis_largest_fov() {
    // Thesis §4.4.1: D = 1280, h = 10 m, M = 500 m, 0.2 px/m → 14.66° (0.256 rad).
    let Some(out) = run(
        "range",
        &[
            "--camera-height",
            "10",
            "--image",
            "1280x720",
            "--diagonal-px",
            "1280",
            "--required-px-per-m",
            "0.2",
            "--range",
            "500",
        ],
    ) else {
        return;
    };
    let v = json(&out);
    let fov = v["max_fov_deg"].as_f64().unwrap();
    assert!((fov - 14.66).abs() < 0.01, "max FOV {fov}°");
}

#[test]
fn range_pixel_and_range_are_inverse() {
    let common = ["--camera-height", "27", "--image", "1280x720", "--fov-deg", "20", "--horizon", "300,310"];
    let mut a: Vec<&str> = common.to_vec();
    a.extend(["--range", "600", "--bearing", "3"]);
    let Some(out) = run("range", &a) else { return };
    let v = json(&out);
    let px = v["pixel"].as_array().unwrap();
    let (x, y) = (px[0].as_f64().unwrap(), px[1].as_f64().unwrap());
    let p = format!("{x},{y}");
    let mut b: Vec<&str> = common.to_vec();
    b.extend(["--pixel", &p]);
    let back = json(&run("range", &b).unwrap());
    let r = back["range_m"].as_f64().unwrap();
    assert!((r - 600.0).abs() < 0.01, "range {r} m back from pixel {p}");
    assert!((back["bearing_deg"].as_f64().unwrap() - 3.0).abs() < 1e-3);
    assert_eq!(back["method"], "trig");
}

#[test]
fn range_rejects_bad_geometry_with_typed_messages() {
    let base = ["--image", "1280x720", "--fov-deg", "20", "--horizon", "300,310"];
    for (h, extra, needle) in [("-5", ["--pixel", "640,500"], "height"), ("27", ["--pixel", "640,100"], "above")] {
        let mut a = vec!["--camera-height", h];
        a.extend(base);
        a.extend(extra);
        let Some(out) = run("range", &a) else { return };
        assert!(!out.status.success(), "{a:?} should fail");
        let err = String::from_utf8_lossy(&out.stderr).to_lowercase();
        assert!(err.contains(needle), "{a:?}: stderr {err:?} should mention {needle:?}");
    }
    let mut a = vec!["--camera-height", "27", "--image", "1280x720", "--fov-deg", "190", "--horizon", "300,310"];
    a.extend(["--pixel", "640,500"]);
    let out = run("range", &a).unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).to_lowercase().contains("fov"));
}

#[test]
fn monitor_runs_end_to_end_on_the_builtin_clip() {
    let dir = temp_dir("monitor");
    let outd = dir.join("out");
    let Some(out) = run("monitor", &["--frames", "8", "--out", outd.to_str().unwrap()]) else { return };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(outd.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["frames_read"], 8);
    assert_eq!(summary["frames_with_horizon"], 8, "{summary}");
    // The marker buoy at 400 m is ranged within 1%.
    let e = summary["buoy_median_relative_range_error"].as_f64().unwrap();
    assert!(e < 0.01, "buoy range error {e}");
    let lines = std::fs::read_to_string(outd.join("track.jsonl")).unwrap();
    assert_eq!(lines.lines().count(), 8);
    for l in lines.lines() {
        let v: serde_json::Value = serde_json::from_str(l).unwrap();
        assert!(v["zone"].is_array() && v["horizon"]["y_left"].is_number(), "{v}");
    }
    for i in 0..8 {
        assert!(outd.join("frames").join(format!("{i:06}.png")).exists());
    }
    // The H.264 video decodes back to the same number of frames.
    let video = outd.join("overlay.mp4");
    assert_eq!(summary["video"].as_str().map(Path::new), Some(video.as_path()));
    let (n, err) = rhvm::sensors::decode_mp4_file(&video);
    assert!(err.is_none(), "overlay.mp4: {err:?}");
    assert_eq!(n, 8);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn monitor_records_unreadable_frames_and_goes_on() {
    let dir = temp_dir("monitor-bad");
    let frames = dir.join("in");
    std::fs::create_dir_all(&frames).unwrap();
    let mut sim = rhvm::sim::Simulator::preset(rhvm::sim::Preset::Clear, 3).unwrap();
    for i in 0..4 {
        let (img, _) = sim.frame(i).unwrap();
        img.save(frames.join(format!("f{i}.png"))).unwrap();
    }
    std::fs::write(frames.join("f2.png"), b"\x89PNG\r\n\x1a\n truncated").unwrap();
    let outd = dir.join("out");
    let Some(out) = run(
        "monitor",
        &[
            frames.to_str().unwrap(),
            "--camera-height",
            "20",
            "--fov-deg",
            "60",
            "--no-video",
            "--out",
            outd.to_str().unwrap(),
        ],
    ) else {
        return;
    };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = std::fs::read_to_string(outd.join("track.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(lines[2]["error"].is_string(), "{}", lines[2]);
    assert!(lines[3]["horizon"].is_object(), "processing continued after the bad frame");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(outd.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["unreadable_frames"], 1);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn missing_inputs_exit_non_zero_with_a_clear_message() {
    for (name, extra) in [("monitor", &["--camera-height", "20", "--fov-deg", "20"][..]), ("horizon", &[][..])] {
        let mut args = vec!["/no/such/footage"];
        args.extend(extra);
        let Some(out) = run(name, &args) else { continue };
        assert!(!out.status.success(), "{name} should fail");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("/no/such/footage"), "{name}: {err}");
    }
}

#[test]
fn horizon_reads_footage_through_the_sensors_traits() {
    // A short simulated clip written as Y4M, read back by the horizon example.
    let dir = temp_dir("horizon-y4m");
    let path = dir.join("clip.y4m");
    {
        use rhvm::sensors::{CameraId, Frame, FrameData, FrameSink, Y4mWriter};
        let mut sim = rhvm::sim::Simulator::preset(rhvm::sim::Preset::Clear, 2).unwrap();
        let mut w = Y4mWriter::create(&path, 25.0).unwrap();
        for i in 0..6 {
            let (img, _) = sim.frame(i).unwrap();
            w.write_frame(&Frame::new(i as f64 / 25.0, CameraId(0), i as u64, FrameData::Rgb8(img))).unwrap();
        }
        w.finish().unwrap();
    }
    let csv = dir.join("h.csv");
    let Some(out) = run("horizon", &[path.to_str().unwrap(), "--csv", csv.to_str().unwrap()]) else { return };
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    assert_eq!(rows.len(), 6);
    assert!(rows.iter().all(|r| r.split(',').nth(2).is_some_and(|y| !y.is_empty())), "{text}");
    let _ = std::fs::remove_dir_all(&dir);
}
