//! Through a 512 kb/s shaped loopback link (a token-bucket proxy in the
//! test), the client gets ≥ 3 pictures per second of 1280 × 720 video and
//! the metadata of every frame, even though pictures are dropped.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] functions

mod common;

use std::collections::BTreeSet;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use futures_util::StreamExt;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio_tungstenite::tungstenite::Message;

/// Starts a proxy to `target` whose downstream direction (server → client)
/// is limited to `bps` bits per second by a token bucket with a 4 KiB burst.
async fn shaped_proxy(target: SocketAddr, bps: f64) -> SocketAddr {
    let l = TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = l.local_addr().unwrap();
    tokio::spawn(async move {
        while let Ok((client, _)) = l.accept().await {
            let server = TcpStream::connect(target).await.unwrap();
            let (mut cr, mut cw) = client.into_split();
            let (mut sr, mut sw) = server.into_split();
            tokio::spawn(async move {
                let _ = tokio::io::copy(&mut cr, &mut sw).await;
            });
            tokio::spawn(async move {
                let rate = bps / 8.0;
                let burst = 4096.0;
                let mut tokens = burst;
                let mut last = Instant::now();
                let mut buf = vec![0u8; 1024];
                loop {
                    let n = match sr.read(&mut buf).await {
                        Ok(0) | Err(_) => break,
                        Ok(n) => n,
                    };
                    loop {
                        let now = Instant::now();
                        tokens = (tokens + now.duration_since(last).as_secs_f64() * rate).min(burst);
                        last = now;
                        if tokens >= n as f64 {
                            tokens -= n as f64;
                            break;
                        }
                        tokio::time::sleep(Duration::from_secs_f64((n as f64 - tokens) / rate)).await;
                    }
                    if cw.write_all(&buf[..n]).await.is_err() {
                        break;
                    }
                }
            });
        }
    });
    addr
}

#[test]
fn shaped_512_kbps_link() {
    let st = common::station("bandwidth", &["sim:foggy:loop=8"], 1280, 720, 8.0, Some(512.0));
    let token = st.tokens().viewer().to_string();
    let rt = tokio::runtime::Runtime::new().unwrap();
    let (pictures, metas, picture_frames, bytes, secs) = rt.block_on(async {
        let proxy = shaped_proxy(st.addr(), 512_000.0).await;
        let (mut ws, _) = tokio_tungstenite::connect_async(format!("ws://{proxy}/ws?token={token}")).await.unwrap();
        let mut metas = BTreeSet::new();
        let mut picture_frames = Vec::new();
        let mut bytes = 0usize;
        let (mut meta_bytes, mut pic_bytes) = (0usize, 0usize);
        let (warm, measure) = (Duration::from_secs(4), Duration::from_secs(12));
        let t0 = Instant::now();
        let mut t_start = None;
        while t0.elapsed() < warm + measure {
            let Ok(Some(Ok(m))) = tokio::time::timeout(Duration::from_secs(5), ws.next()).await else { break };
            bytes += m.len();
            let measuring = t0.elapsed() >= warm;
            if measuring && t_start.is_none() {
                t_start = Some(Instant::now());
                bytes = 0;
            }
            match m {
                Message::Text(t) => {
                    if measuring {
                        meta_bytes += t.len();
                    }
                    let v: serde_json::Value = serde_json::from_str(t.as_str()).unwrap();
                    if v["type"] == "meta" {
                        metas.insert(v["frame"].as_u64().unwrap());
                    }
                }
                Message::Binary(b) => {
                    assert_eq!(b[0], 1, "JPEG codec byte");
                    let frame = u64::from_le_bytes(b[3..11].try_into().unwrap());
                    if measuring {
                        pic_bytes += b.len();
                        // Every picture decodes to a full 1280 × 720 frame.
                        let img = image::load_from_memory(&b[11..]).unwrap();
                        assert_eq!((img.width(), img.height()), (1280, 720));
                        picture_frames.push(frame);
                    }
                }
                _ => {}
            }
        }
        let secs = t_start.map_or(0.0, |t| t.elapsed().as_secs_f64());
        println!("measured: {meta_bytes} B of metadata, {pic_bytes} B of pictures");
        (picture_frames.len(), metas, picture_frames, bytes, secs)
    });
    let stats = st.stats().clone();
    st.stop();
    let fps = pictures as f64 / secs;
    let kbps = bytes as f64 * 8.0 / secs / 1000.0;
    let processed = stats.total_frames();
    println!(
        "512 kb/s link: {pictures} pictures in {secs:.1} s = {fps:.2} fps, {} metadata records, {kbps:.0} kb/s received, \
         {processed} frames processed, {} pictures dropped at the server",
        metas.len(),
        stats.video_dropped.load(std::sync::atomic::Ordering::Relaxed)
    );
    assert!(fps >= 3.0, "only {fps:.2} pictures per second through 512 kb/s");
    assert!(kbps <= 512.0 * 1.05, "{kbps} kb/s through a 512 kb/s link");
    // The metadata of every frame arrived: no gaps from first to last.
    let (lo, hi) = (*metas.first().unwrap(), *metas.last().unwrap());
    assert_eq!(metas.len() as u64, hi - lo + 1, "metadata gaps");
    // Each picture's metadata arrived too, and some frames had metadata only.
    for f in &picture_frames {
        assert!(metas.contains(f), "picture of frame {f} without metadata");
    }
    assert!(metas.len() > picture_frames.len(), "no picture was dropped: the test proves nothing about drops");
}
