//! TLS with rustls (the `ring` provider): required for any address but
//! loopback, with a certificate from PEM files or a self-signed one made
//! at start-up (rcgen).

use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use axum::Router;
use tokio::net::{TcpListener, TcpStream};
use tokio_rustls::TlsAcceptor;
use tokio_rustls::rustls::ServerConfig;
use tokio_rustls::rustls::pki_types::pem::PemObject;
use tokio_rustls::rustls::pki_types::{CertificateDer, PrivateKeyDer};

use crate::{Result, StationError};

/// How the station uses TLS.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum TlsMode {
    /// Plain HTTP on loopback, TLS with a self-signed certificate on any
    /// other address (the default).
    #[default]
    Auto,
    /// Plain HTTP; refused for any address but loopback.
    Off,
    /// TLS with a self-signed certificate made at start-up.
    SelfSigned,
    /// TLS with a certificate chain and private key from PEM files.
    Files {
        /// Certificate chain (PEM).
        cert: PathBuf,
        /// Private key (PEM).
        key: PathBuf,
    },
}

/// A resolved TLS set-up.
#[derive(Debug, Clone)]
pub struct TlsSetup {
    /// The rustls configuration.
    pub config: Arc<ServerConfig>,
    /// The leaf certificate (PEM), for clients to trust.
    pub cert_pem: String,
}

fn tls_err(e: impl std::fmt::Display) -> StationError {
    StationError::Tls(e.to_string())
}

/// The `ring` crypto provider. rustls 0.23.48 deprecates it for lacking
/// post-quantum key exchange; the alternative (aws-lc-rs) needs cmake and a
/// C toolchain build, which this project avoids.
#[allow(deprecated)]
#[must_use]
pub fn ring_provider() -> tokio_rustls::rustls::crypto::CryptoProvider {
    tokio_rustls::rustls::crypto::ring::default_provider()
}

fn server_config(certs: Vec<CertificateDer<'static>>, key: PrivateKeyDer<'static>) -> Result<Arc<ServerConfig>> {
    let provider = Arc::new(ring_provider());
    let mut cfg = ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(tls_err)?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(tls_err)?;
    cfg.alpn_protocols = vec![b"http/1.1".to_vec()];
    Ok(Arc::new(cfg))
}

impl TlsMode {
    /// The TLS set-up for listening on `bind` (`None`: plain HTTP).
    ///
    /// # Errors
    /// [`StationError::InvalidParameter`] for [`TlsMode::Off`] on a
    /// non-loopback address; [`StationError::Tls`] for unreadable or
    /// mismatched certificate files.
    pub fn resolve(&self, bind: &SocketAddr) -> Result<Option<TlsSetup>> {
        let loopback = bind.ip().is_loopback();
        match self {
            Self::Off if !loopback => Err(StationError::InvalidParameter {
                name: "tls",
                reason: format!("{bind} is not a loopback address: remote access needs TLS"),
            }),
            Self::Off => Ok(None),
            Self::Auto if loopback => Ok(None),
            Self::Auto | Self::SelfSigned => {
                let mut names = vec!["localhost".to_string(), "127.0.0.1".to_string()];
                if !bind.ip().is_unspecified() {
                    names.push(bind.ip().to_string());
                }
                let ck = rcgen::generate_simple_self_signed(names).map_err(tls_err)?;
                let cert_pem = ck.cert.pem();
                let key = PrivateKeyDer::try_from(ck.key_pair.serialize_der()).map_err(tls_err)?;
                let config = server_config(vec![ck.cert.der().clone()], key)?;
                Ok(Some(TlsSetup { config, cert_pem }))
            }
            Self::Files { cert, key } => {
                let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
                    .map_err(|e| StationError::Tls(format!("{}: {e}", cert.display())))?
                    .collect::<std::result::Result<_, _>>()
                    .map_err(|e| StationError::Tls(format!("{}: {e}", cert.display())))?;
                if certs.is_empty() {
                    return Err(StationError::Tls(format!("{}: no certificate", cert.display())));
                }
                let k = PrivateKeyDer::from_pem_file(key)
                    .map_err(|e| StationError::Tls(format!("{}: {e}", key.display())))?;
                let cert_pem =
                    std::fs::read_to_string(cert).map_err(|e| StationError::io(cert.display().to_string(), &e))?;
                Ok(Some(TlsSetup { config: server_config(certs, k)?, cert_pem }))
            }
        }
    }
}

/// Hands axum connections whose TLS handshake has finished; handshakes run
/// in tasks of their own with a time limit, so a slow client does not hold
/// up the others.
struct TlsListener {
    rx: tokio::sync::mpsc::Receiver<(tokio_rustls::server::TlsStream<TcpStream>, SocketAddr)>,
    local: SocketAddr,
}

impl axum::serve::Listener for TlsListener {
    type Io = tokio_rustls::server::TlsStream<TcpStream>;
    type Addr = SocketAddr;

    async fn accept(&mut self) -> (Self::Io, Self::Addr) {
        match self.rx.recv().await {
            Some(x) => x,
            None => std::future::pending().await,
        }
    }

    fn local_addr(&self) -> std::io::Result<Self::Addr> {
        Ok(self.local)
    }
}

/// Serves `app` over TLS on `listener` until `shutdown` fires.
pub(crate) async fn serve_tls(
    listener: TcpListener,
    config: Arc<ServerConfig>,
    app: Router,
    shutdown: tokio::sync::oneshot::Receiver<()>,
) {
    let Ok(local) = listener.local_addr() else { return };
    let (tx, rx) = tokio::sync::mpsc::channel(64);
    let acceptor = TlsAcceptor::from(config);
    let accept_task = tokio::spawn(async move {
        loop {
            let (tcp, addr) = match listener.accept().await {
                Ok(x) => x,
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                    continue;
                }
            };
            let (acc, tx) = (acceptor.clone(), tx.clone());
            tokio::spawn(async move {
                if let Ok(Ok(s)) = tokio::time::timeout(Duration::from_secs(10), acc.accept(tcp)).await {
                    let _ = tx.send((s, addr)).await;
                }
            });
        }
    });
    let _ = axum::serve(TlsListener { rx, local }, app.into_make_service())
        .with_graceful_shutdown(async move {
            let _ = shutdown.await;
        })
        .await;
    accept_task.abort();
}
