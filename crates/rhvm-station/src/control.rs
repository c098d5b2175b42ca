//! The control channel: typed commands, each answered by an [`Ack`], and a
//! token-bucket rate limit per session.

use serde::{Deserialize, Serialize};

use crate::{Result, StationError};

/// A command from an operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "cmd", rename_all = "snake_case", deny_unknown_fields)]
pub enum Command {
    /// Sets the mitigation-zone radius, metres.
    SetZoneRadius {
        /// Camera (`None`: all).
        #[serde(default)]
        camera: Option<u16>,
        /// Radius, m.
        radius_m: f64,
    },
    /// Sets the camera height above the sea, metres.
    SetCameraHeight {
        /// Camera (`None`: all).
        #[serde(default)]
        camera: Option<u16>,
        /// Height, m.
        height_m: f64,
    },
    /// Sets the sound source's position relative to the camera.
    SetSource {
        /// Camera (`None`: all).
        #[serde(default)]
        camera: Option<u16>,
        /// Distance, m.
        distance_m: f64,
        /// Bearing from the optical axis, degrees (positive right).
        bearing_deg: f64,
    },
    /// Switches dehazing on or off.
    SetDehaze {
        /// Camera (`None`: all).
        #[serde(default)]
        camera: Option<u16>,
        /// On or off.
        on: bool,
    },
    /// Starts recording every frame as evidence (one record per second per
    /// camera).
    StartRecording,
    /// Stops recording.
    StopRecording,
    /// Records a snapshot of the next frame.
    Snapshot {
        /// Camera (`None`: all).
        #[serde(default)]
        camera: Option<u16>,
    },
    /// Writes the evidence report (`report.html`).
    ExportReport,
}

/// A command with the client's identifier, echoed in the [`Ack`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Request {
    /// Client-chosen identifier.
    pub id: u64,
    /// The command.
    #[serde(flatten)]
    pub command: Command,
}

/// The answer to one request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Ack {
    /// Always `"ack"`.
    #[serde(rename = "type")]
    pub kind: String,
    /// The request's identifier (`None` when it could not be parsed).
    pub id: Option<u64>,
    /// Whether it was carried out.
    pub ok: bool,
    /// Why not, or what was done.
    pub message: String,
}

impl Ack {
    /// A success.
    #[must_use]
    pub fn ok(id: u64, message: impl Into<String>) -> Self {
        Self { kind: "ack".into(), id: Some(id), ok: true, message: message.into() }
    }
    /// A refusal.
    #[must_use]
    pub fn err(id: Option<u64>, message: impl Into<String>) -> Self {
        Self { kind: "ack".into(), id, ok: false, message: message.into() }
    }
}

/// Longest control message accepted, bytes.
pub const MAX_COMMAND_BYTES: usize = 4096;

/// Parses one control message.
///
/// # Errors
/// [`StationError::Command`] for an oversized, malformed or unknown
/// command, or one whose numbers are out of range.
pub fn parse_request(text: &str) -> Result<Request> {
    if text.len() > MAX_COMMAND_BYTES {
        return Err(StationError::Command(format!("{} bytes is over {MAX_COMMAND_BYTES}", text.len())));
    }
    let r: Request = serde_json::from_str(text).map_err(|e| StationError::Command(e.to_string()))?;
    let check = |name: &str, v: f64, lo: f64, hi: f64| {
        if v.is_finite() && v > lo && v <= hi {
            Ok(())
        } else {
            Err(StationError::Command(format!("{name} must be in ({lo}, {hi}], got {v}")))
        }
    };
    match &r.command {
        Command::SetZoneRadius { radius_m, .. } => check("radius_m", *radius_m, 0.0, 100_000.0)?,
        Command::SetCameraHeight { height_m, .. } => check("height_m", *height_m, 0.0, 10_000.0)?,
        Command::SetSource { distance_m, bearing_deg, .. } => {
            check("distance_m", *distance_m, 0.0, 100_000.0)?;
            check("bearing_deg", *bearing_deg, -360.0, 360.0)?;
        }
        _ => {}
    }
    Ok(r)
}

/// A token bucket: `rate` tokens per second up to `burst`.
#[derive(Debug, Clone)]
pub struct TokenBucket {
    rate: f64,
    burst: f64,
    tokens: f64,
    last: f64,
}

impl TokenBucket {
    /// A full bucket.
    ///
    /// # Errors
    /// [`StationError::InvalidParameter`] unless `rate` > 0 and `burst` ≥ 1.
    pub fn new(rate: f64, burst: f64) -> Result<Self> {
        if !(rate.is_finite() && rate > 0.0 && burst.is_finite() && burst >= 1.0) {
            return Err(StationError::InvalidParameter {
                name: "rate limit",
                reason: format!("need rate > 0 and burst ≥ 1, got {rate}, {burst}"),
            });
        }
        Ok(Self { rate, burst, tokens: burst, last: f64::NAN })
    }

    fn refill(&mut self, now_s: f64) {
        if self.last.is_finite() && now_s > self.last {
            self.tokens = (self.tokens + (now_s - self.last) * self.rate).min(self.burst);
        }
        if !self.last.is_finite() || now_s > self.last {
            self.last = now_s;
        }
    }

    /// Takes `n` tokens at time `now_s` if there are that many.
    pub fn try_take(&mut self, now_s: f64, n: f64) -> bool {
        self.refill(now_s);
        if self.tokens >= n {
            self.tokens -= n;
            true
        } else {
            false
        }
    }

    /// Takes `n` tokens at time `now_s`, going into debt if need be;
    /// returns how many seconds until the balance is back to zero.
    pub fn take_debt(&mut self, now_s: f64, n: f64) -> f64 {
        self.refill(now_s);
        self.tokens -= n;
        if self.tokens >= 0.0 { 0.0 } else { -self.tokens / self.rate }
    }

    /// Tokens available at `now_s`.
    pub fn available(&mut self, now_s: f64) -> f64 {
        self.refill(now_s);
        self.tokens
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_commands_and_rejects_junk() {
        let r = parse_request(r#"{"id":7,"cmd":"set_zone_radius","radius_m":800}"#).unwrap();
        assert_eq!(r.id, 7);
        assert_eq!(r.command, Command::SetZoneRadius { camera: None, radius_m: 800.0 });
        let r = parse_request(r#"{"id":1,"cmd":"set_dehaze","camera":1,"on":true}"#).unwrap();
        assert_eq!(r.command, Command::SetDehaze { camera: Some(1), on: true });
        for junk in [
            "",
            "nonsense",
            r#"{"id":1,"cmd":"format_disk"}"#,
            r#"{"id":1,"cmd":"set_zone_radius","radius_m":-5}"#,
            r#"{"id":1,"cmd":"set_zone_radius","radius_m":1e300}"#,
            r#"{"id":1,"cmd":"set_zone_radius"}"#,
            r#"{"cmd":"snapshot"}"#,
            r#"{"id":1,"cmd":"set_source","distance_m":100,"bearing_deg":720}"#,
        ] {
            assert!(matches!(parse_request(junk), Err(StationError::Command(_))), "{junk:?} accepted");
        }
        assert!(parse_request(&"x".repeat(MAX_COMMAND_BYTES + 1)).is_err());
    }

    #[test]
    fn token_bucket_limits_rate() {
        let mut b = TokenBucket::new(5.0, 10.0).unwrap();
        // A burst of 10 passes, the 11th does not.
        let n = (0..20).filter(|_| b.try_take(0.0, 1.0)).count();
        assert_eq!(n, 10);
        // Over the next 2 s, 5 per second come back.
        let n = (0..200).filter(|i| b.try_take(f64::from(*i) * 0.01, 1.0)).count();
        assert!((9..=11).contains(&n), "{n}");
        assert!(TokenBucket::new(0.0, 1.0).is_err());
        let mut d = TokenBucket::new(1000.0, 1000.0).unwrap();
        assert!((d.take_debt(0.0, 3000.0) - 2.0).abs() < 1e-9);
    }
}
