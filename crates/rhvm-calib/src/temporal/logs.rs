//! Readers of the logs the `align` tool takes: the IMU CSV of
//! `rhvm-sensors` (`t,gx,gy,gz,ax,ay,az[,mx,my,mz]`), camera poses
//! (`t,qw,qx,qy,qz[,tx,ty,tz]`: the pattern's rotation `R_CP` in the camera
//! frame) and horizons (`t,y_left,y_right`, pixels at x = 0 and x = w − 1).
//! Blank lines, `#` comments and a header row are skipped. Every bad or
//! inconsistent line (a NaN, a wrong field count, a time going backwards, a
//! quaternion that is not unit) is a [`CalibError::Log`] naming the log and
//! the line.
//!
//! ```
//! use rhvm_calib::temporal::logs::read_horizon_csv;
//! let log = "t,y_left,y_right\n0.00,350.5,362.0\n0.04,351.0,NaN\n";
//! let e = read_horizon_csv(log.as_bytes(), 1280).unwrap_err();
//! assert!(e.to_string().contains("line 3"), "{e}");
//! ```

use crate::error::CalibError;
use rhvm_core::Horizon;
use rhvm_core::nalgebra::UnitQuaternion;
use rhvm_sensors::{ImuCsvParser, LogReader, SensorError};
use std::io::BufRead;

/// An IMU log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ImuLog {
    /// Times, seconds, as logged (retrieval).
    pub times: Vec<f64>,
    /// Gyroscope, rad/s.
    pub gyro: Vec<[f64; 3]>,
    /// Accelerometer, m/s².
    pub accel: Vec<[f64; 3]>,
    /// Magnetometer (the log's unit), when every line has it.
    pub mag: Option<Vec<[f64; 3]>>,
    /// The 1-based line of each sample.
    pub lines: Vec<u64>,
}

fn log_err(log: &'static str, line: u64, reason: impl Into<String>) -> CalibError {
    CalibError::Log { log, line, reason: reason.into() }
}

fn check_time(log: &'static str, line: u64, t: f64, last: Option<(f64, u64)>) -> Result<(), CalibError> {
    if let Some((tl, ll)) = last
        && t < tl
    {
        return Err(log_err(log, line, format!("time {t} s goes backwards from {tl} s on line {ll}")));
    }
    Ok(())
}

/// Reads an IMU CSV log.
///
/// # Errors
/// [`CalibError::Log`] for a bad line or a time going backwards, and for an
/// I/O failure (line 0); [`CalibError::TooFewSamples`] for an empty log.
pub fn read_imu_csv<R: BufRead>(reader: R) -> Result<ImuLog, CalibError> {
    let mut r = LogReader::new(reader, ImuCsvParser::default());
    let mut out = ImuLog { mag: Some(Vec::new()), ..ImuLog::default() };
    let mut last = None;
    loop {
        let rec = match r.next_record() {
            Ok(Some(rec)) => rec,
            Ok(None) => break,
            Err(SensorError::Parse { line, kind }) => return Err(log_err("imu", line, kind.to_string())),
            Err(e) => return Err(log_err("imu", 0, e.to_string())),
        };
        let Some(s) = rec.value.sensors else {
            return Err(log_err("imu", rec.line, "no gyroscope/accelerometer values"));
        };
        check_time("imu", rec.line, rec.t, last)?;
        last = Some((rec.t, rec.line));
        out.times.push(rec.t);
        out.gyro.push(s.gyro);
        out.accel.push(s.accel);
        match (s.mag, out.mag.as_mut()) {
            (Some(m), Some(v)) => v.push(m),
            _ => out.mag = None,
        }
        out.lines.push(rec.line);
    }
    if out.times.is_empty() {
        return Err(CalibError::TooFewSamples { what: "IMU log samples", needed: 1, got: 0 });
    }
    Ok(out)
}

/// Splits the data lines of a small CSV log into numbers, checking the
/// field count and finiteness, and calls `row` with (line, fields).
fn read_rows<R: BufRead>(
    reader: R,
    log: &'static str,
    counts: &[usize],
    mut row: impl FnMut(u64, &[f64]) -> Result<(), CalibError>,
) -> Result<usize, CalibError> {
    let mut n = 0;
    let mut seen_data = false;
    for (i, line) in reader.lines().enumerate() {
        let no = i as u64 + 1;
        let line = line.map_err(|e| log_err(log, no, format!("cannot read: {e}")))?;
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        if !seen_data && fields[0].parse::<f64>().is_err() && fields[0].starts_with(|c: char| c.is_ascii_alphabetic()) {
            continue; // the header
        }
        if !counts.contains(&fields.len()) {
            return Err(log_err(log, no, format!("{} fields, expected {counts:?}", fields.len())));
        }
        let mut v = Vec::with_capacity(fields.len());
        for (j, f) in fields.iter().enumerate() {
            match f.parse::<f64>() {
                Ok(x) if x.is_finite() => v.push(x),
                _ => return Err(log_err(log, no, format!("field {} is not a finite number: {f:?}", j + 1))),
            }
        }
        seen_data = true;
        row(no, &v)?;
        n += 1;
    }
    Ok(n)
}

/// A camera-pose log: pattern rotations `R_CP` at times.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct PoseLog {
    /// Times, seconds.
    pub times: Vec<f64>,
    /// `R_CP` of each frame.
    pub r_cp: Vec<UnitQuaternion<f64>>,
    /// The 1-based line of each pose.
    pub lines: Vec<u64>,
}

/// Reads a camera-pose CSV (`t,qw,qx,qy,qz[,tx,ty,tz]`).
///
/// # Errors
/// [`CalibError::Log`] naming the line; [`CalibError::TooFewSamples`] for
/// an empty log.
pub fn read_pose_csv<R: BufRead>(reader: R) -> Result<PoseLog, CalibError> {
    let mut out = PoseLog::default();
    let mut last = None;
    read_rows(reader, "camera poses", &[5, 8], |line, v| {
        check_time("camera poses", line, v[0], last)?;
        last = Some((v[0], line));
        let q = super::unit_quaternion_wxyz([v[1], v[2], v[3], v[4]], 1e-3)
            .map_err(|e| log_err("camera poses", line, e.to_string()))?;
        out.times.push(v[0]);
        out.r_cp.push(q);
        out.lines.push(line);
        Ok(())
    })?;
    if out.times.is_empty() {
        return Err(CalibError::TooFewSamples { what: "camera poses", needed: 1, got: 0 });
    }
    Ok(out)
}

/// A horizon log.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HorizonLog {
    /// Times, seconds.
    pub times: Vec<f64>,
    /// The horizons.
    pub horizons: Vec<Horizon>,
    /// The 1-based line of each horizon.
    pub lines: Vec<u64>,
}

/// Reads a horizon CSV (`t,y_left,y_right`) for images `width` pixels wide.
///
/// # Errors
/// [`CalibError::Log`] naming the line; [`CalibError::TooFewSamples`] for
/// an empty log; [`CalibError::Core`] for `width < 2`.
pub fn read_horizon_csv<R: BufRead>(reader: R, width: u32) -> Result<HorizonLog, CalibError> {
    Horizon::new(0.0, 0.0, width)?;
    let mut out = HorizonLog::default();
    let mut last = None;
    read_rows(reader, "horizons", &[3], |line, v| {
        check_time("horizons", line, v[0], last)?;
        last = Some((v[0], line));
        out.times.push(v[0]);
        out.horizons.push(Horizon::new(v[1], v[2], width).map_err(|e| log_err("horizons", line, e.to_string()))?);
        out.lines.push(line);
        Ok(())
    })?;
    if out.times.is_empty() {
        return Err(CalibError::TooFewSamples { what: "horizons", needed: 1, got: 0 });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn imu_log_errors_name_the_line() {
        let good = "t,gx,gy,gz,ax,ay,az,mx,my,mz\n0.00,0,0,0,0,-9.8,0,1,0,0\n0.02,0,0,0,0,-9.8,0,1,0,0\n";
        let log = read_imu_csv(good.as_bytes()).unwrap();
        assert_eq!(log.times, vec![0.0, 0.02]);
        assert_eq!(log.lines, vec![2, 3]);
        let nan = "0.00,0,0,0,0,-9.8,0,1,0,0\n0.02,0,NaN,0,0,-9.8,0,1,0,0\n";
        let e = read_imu_csv(nan.as_bytes()).unwrap_err();
        assert!(matches!(e, CalibError::Log { line: 2, .. }), "{e}");
        let back = "0.00,0,0,0,0,-9.8,0,1,0,0\n0.04,0,0,0,0,-9.8,0,1,0,0\n0.02,0,0,0,0,-9.8,0,1,0,0\n";
        let e = read_imu_csv(back.as_bytes()).unwrap_err();
        assert!(matches!(e, CalibError::Log { line: 3, .. }), "{e}");
        assert!(e.to_string().contains("backwards"), "{e}");
        let short = "0.00,0,0,0\n";
        assert!(matches!(read_imu_csv(short.as_bytes()), Err(CalibError::Log { line: 1, .. })));
        assert!(matches!(read_imu_csv("".as_bytes()), Err(CalibError::TooFewSamples { .. })));
    }

    #[test]
    fn pose_and_horizon_logs() {
        let p = "# poses\nt,qw,qx,qy,qz\n0.0,1,0,0,0\n0.04,0.7071068,0.7071068,0,0\n";
        let log = read_pose_csv(p.as_bytes()).unwrap();
        assert_eq!(log.r_cp.len(), 2);
        let bad = "0.0,1,0,0,0\n0.04,2,0,0,0\n";
        let e = read_pose_csv(bad.as_bytes()).unwrap_err();
        assert!(matches!(e, CalibError::Log { line: 2, .. }), "{e}");
        let h = "0.0,350,360\n0.04,351,361,7\n";
        assert!(matches!(read_horizon_csv(h.as_bytes(), 1280), Err(CalibError::Log { line: 2, .. })));
        let h = "0.0,350,360\n0.04,351,361\n";
        assert_eq!(read_horizon_csv(h.as_bytes(), 1280).unwrap().horizons[1].y_right, 361.0);
    }
}
