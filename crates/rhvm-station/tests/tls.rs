//! TLS (rustls, ring): a self-signed station answers over TLS to a client
//! that trusts its certificate, refuses plain HTTP, and the token rules
//! still hold; plain HTTP is refused for non-loopback addresses.

#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers outside #[test] functions

mod common;

use std::net::SocketAddr;
use std::sync::Arc;

use rhvm_station::{CameraSpec, Station, StationConfig, StationError, TlsMode};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_rustls::TlsConnector;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, ServerName};
use tokio_rustls::rustls::{ClientConfig, RootCertStore};

async fn https_get(addr: SocketAddr, cert_pem: &str, path: &str, auth: Option<&str>) -> (u16, String) {
    let mut roots = RootCertStore::empty();
    roots.add(CertificateDer::from_pem_slice(cert_pem.as_bytes()).unwrap()).unwrap();
    let provider = Arc::new(rhvm_station::tls::ring_provider());
    let cfg = ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .unwrap()
        .with_root_certificates(roots)
        .with_no_client_auth();
    let tcp = TcpStream::connect(addr).await.unwrap();
    let mut s =
        TlsConnector::from(Arc::new(cfg)).connect(ServerName::try_from("localhost").unwrap(), tcp).await.unwrap();
    let mut req = format!("GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n");
    if let Some(t) = auth {
        req.push_str(&format!("Authorization: Bearer {t}\r\n"));
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).await.unwrap();
    let mut buf = Vec::new();
    let _ = s.read_to_end(&mut buf).await;
    let text = String::from_utf8_lossy(&buf).to_string();
    let code = text.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, text)
}

#[test]
fn tls_self_signed() {
    let cfg = StationConfig {
        cameras: vec!["sim:foggy".parse::<CameraSpec>().unwrap()],
        width: 320,
        height: 180,
        bind: SocketAddr::from(([127, 0, 0, 1], 0)),
        evidence_dir: common::temp_dir("tls"),
        tls: TlsMode::SelfSigned,
        ..StationConfig::default()
    };
    let st = Station::start(cfg).unwrap();
    assert!(st.is_tls());
    assert!(st.url().starts_with("https://"));
    let pem = st.certificate_pem().unwrap().to_string();
    let addr = st.addr();
    let op = st.tokens().operator().to_string();
    let rt = tokio::runtime::Runtime::new().unwrap();
    rt.block_on(async {
        let (c, body) = https_get(addr, &pem, "/api/info", Some(&op)).await;
        assert_eq!(c, 200, "{body}");
        assert!(body.contains("\"tls\":true"));
        assert_eq!(https_get(addr, &pem, "/api/info", None).await.0, 401);
        // Plain HTTP to the TLS port gets no page.
        let (c, _) = common::get(addr, &format!("/api/info?token={op}")).await;
        assert_ne!(c, 200);
    });
    st.stop();
}

#[test]
fn remote_binds_need_tls() {
    let any = SocketAddr::from(([0, 0, 0, 0], 0));
    assert!(matches!(TlsMode::Off.resolve(&any), Err(StationError::InvalidParameter { name: "tls", .. })));
    assert!(TlsMode::Auto.resolve(&any).unwrap().is_some(), "auto: TLS off loopback");
    assert!(TlsMode::Auto.resolve(&SocketAddr::from(([127, 0, 0, 1], 0))).unwrap().is_none());
    let bad = TlsMode::Files { cert: "/nonexistent.pem".into(), key: "/nonexistent.key".into() };
    assert!(matches!(bad.resolve(&any), Err(StationError::Tls(_))));
    // A station asked for plain HTTP on all interfaces does not start.
    let cfg = StationConfig {
        cameras: vec!["sim:foggy".parse().unwrap()],
        bind: any,
        tls: TlsMode::Off,
        evidence_dir: common::temp_dir("notls"),
        ..StationConfig::default()
    };
    assert!(Station::start(cfg).is_err());
}
