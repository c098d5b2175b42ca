//! Access control: no token → 401 and no stream; a bad token is rejected;
//! control without the operator token is rejected; evidence paths cannot
//! escape the evidence folder; the static files are only the embedded ones.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] functions

mod common;

use std::time::Duration;

use common::{get, http_raw, station};
use futures_util::{SinkExt, StreamExt};
use tokio_tungstenite::tungstenite::{self, Message};

async fn ws_status(url: &str) -> Result<(), u16> {
    match tokio_tungstenite::connect_async(url).await {
        Ok(_) => Ok(()),
        Err(tungstenite::Error::Http(r)) => Err(r.status().as_u16()),
        Err(e) => panic!("{url}: {e}"),
    }
}

#[test]
fn security() {
    let st = station("security", &["sim:foggy"], 320, 180, 8.0, None);
    let addr = st.addr();
    let (op, vw) = (st.tokens().operator().to_string(), st.tokens().viewer().to_string());
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        // No token, and a wrong one: 401 everywhere, the stream included.
        for path in
            ["/", "/app.js", "/api/info", "/ws", "/control", "/report", "/api/evidence", "/evidence/index.jsonl"]
        {
            assert_eq!(get(addr, path).await.0, 401, "{path} without a token");
            assert_eq!(get(addr, &format!("{path}?token=0123456789abcdef0123456789abcdef")).await.0, 401, "{path}");
            let (c, _) = http_raw(addr, &format!("GET {path} HTTP/1.1"), &[("Authorization", "Bearer nope")]).await;
            assert_eq!(c, 401, "{path} with a bad bearer token");
        }
        assert_eq!(ws_status(&format!("ws://{addr}/ws")).await, Err(401));
        assert_eq!(ws_status(&format!("ws://{addr}/ws?token=bad")).await, Err(401));
        // Prefixes and suffixes of the real token are not the token.
        assert_eq!(ws_status(&format!("ws://{addr}/ws?token={}", &op[..31])).await, Err(401));
        assert_eq!(ws_status(&format!("ws://{addr}/ws?token={op}x")).await, Err(401));
        // The viewer may watch but not control.
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/ws?token={vw}")).await.unwrap();
        let first = tokio::time::timeout(Duration::from_secs(20), ws.next()).await.unwrap().unwrap().unwrap();
        assert!(first.to_text().unwrap().contains("\"hello\""));
        assert_eq!(ws_status(&format!("ws://{addr}/control?token={vw}")).await, Err(403));
        assert_eq!(ws_status(&format!("ws://{addr}/control")).await, Err(401));
        // The operator may; every command is acknowledged.
        let (mut ctl, _) = tokio_tungstenite::connect_async(format!("ws://{addr}/control?token={op}")).await.unwrap();
        ctl.send(Message::text(r#"{"id":5,"cmd":"set_zone_radius","radius_m":750}"#)).await.unwrap();
        let ack: serde_json::Value =
            serde_json::from_str(ctl.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
        assert_eq!(ack["id"], 5);
        assert_eq!(ack["ok"], true, "{ack}");
        // Rate limit: a burst of 30 commands, at most the burst (10) + a few refills pass.
        for i in 0..30 {
            ctl.send(Message::text(format!(r#"{{"id":{},"cmd":"snapshot"}}"#, 100 + i))).await.unwrap();
        }
        let mut n_ok = 0;
        let mut n_limited = 0;
        for _ in 0..30 {
            let a: serde_json::Value =
                serde_json::from_str(ctl.next().await.unwrap().unwrap().to_text().unwrap()).unwrap();
            if a["ok"] == true {
                n_ok += 1;
            } else if a["message"].as_str().unwrap().contains("rate limited") {
                n_limited += 1;
            }
        }
        assert!((9..=12).contains(&n_ok), "{n_ok} passed the limiter");
        assert_eq!(n_ok + n_limited, 30);
        // The page and info with a good token.
        let (c, body) = get(addr, &format!("/?token={op}")).await;
        assert_eq!(c, 200);
        assert!(body.contains("RHVM station"));
        let (c, body) = http_raw(addr, "GET /api/info HTTP/1.1", &[("Authorization", &format!("Bearer {vw}"))]).await;
        assert_eq!(c, 200);
        assert!(body.contains("\"viewer\""), "{body}");
        // The cookie set by ?token= works alone.
        let (c, _) = http_raw(addr, "GET /api/info HTTP/1.1", &[("Cookie", &format!("rhvm_token={op}"))]).await;
        assert_eq!(c, 200);
        // Static files: only the embedded ones.
        for p in ["/../Cargo.toml", "/web/app.js", "/src/lib.rs", "/%2e%2e/Cargo.toml", "/etc/passwd"] {
            let (c, _) = get(addr, &format!("{p}?token={op}")).await;
            assert_eq!(c, 404, "{p}");
        }
        // Evidence paths cannot escape (raw requests: no client normalisation).
        std::fs::write(st.evidence().dir().join("secret-sibling-check.txt"), "inside").unwrap();
        let outside = st.evidence().dir().parent().unwrap().join("rhvm-station-outside.txt");
        std::fs::write(&outside, "OUTSIDE-SECRET").unwrap();
        for p in [
            "/evidence/../rhvm-station-outside.txt",
            "/evidence/..%2frhvm-station-outside.txt",
            "/evidence/%2e%2e/rhvm-station-outside.txt",
            "/evidence/img/../../rhvm-station-outside.txt",
            "/evidence//etc/passwd",
            "/evidence/%2fetc%2fpasswd",
            "/evidence/..%5crhvm-station-outside.txt",
            "/evidence/img/%00",
        ] {
            let (c, body) = get(addr, &format!("{p}?token={op}")).await;
            assert_ne!(c, 200, "{p} served");
            assert!(!body.contains("OUTSIDE-SECRET") && !body.contains("root:"), "{p} leaked");
        }
        let (c, body) = get(addr, &format!("/evidence/secret-sibling-check.txt?token={op}")).await;
        assert_eq!((c, body.as_str()), (200, "inside"));
        let _ = std::fs::remove_file(&outside);
        drop(ws);
    });
    st.stop();
}

#[test]
fn evidence_paths_refuse_symlinks_out() {
    let dir = common::temp_dir("symlink");
    let out = common::temp_dir("symlink-target");
    std::fs::write(out.join("x.txt"), "x").unwrap();
    std::os::unix::fs::symlink(&out, dir.join("link")).unwrap();
    std::fs::write(dir.join("ok.txt"), "ok").unwrap();
    use rhvm_station::evidence::resolve_inside;
    assert!(resolve_inside(&dir, "ok.txt").is_ok());
    for bad in ["link/x.txt", "../x", "/etc/passwd", "", ".", "a/./b", "a\\b", "ok.txt\0", "img/../ok.txt"] {
        assert!(resolve_inside(&dir, bad).is_err(), "{bad:?}");
    }
}
