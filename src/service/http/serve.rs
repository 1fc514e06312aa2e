//! The accept loop: HTTP/1.1 connections served by hyper with the limits `axum::serve`
//! does not set. A client must finish its request headers within the header timeout (a
//! connection trickling header bytes is closed, not held for ever), and at most
//! `max_connections` connections are open at once: beyond that, new connections wait in
//! the kernel's backlog instead of taking the file descriptors the database and the
//! uploads need (the process would otherwise fail to accept anything, `/healthz`
//! included, once it ran out of them). One client address holds at most
//! `max_connections_per_ip` of them: its next one is answered 503 at once and closed, so
//! a single host (or a NAT of trickling clients) cannot starve the others.

use std::collections::HashMap;
use std::future::Future;
use std::net::IpAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use axum::Router;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::server::graceful::GracefulShutdown;
use hyper_util::service::TowerToHyperService;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::Semaphore;
use tower::ServiceExt;

/// Limits on connections.
#[derive(Debug, Clone, Copy)]
pub struct ConnectionLimits {
    /// Time a client has for a request's headers, from the connection's start or the
    /// previous response.
    pub header_timeout: Duration,
    /// Connections open at once.
    pub max_connections: usize,
    /// Connections open at once from one client address.
    pub max_connections_per_ip: usize,
}

/// The connections open per client address.
#[derive(Debug, Default, Clone)]
struct PerAddress(Arc<Mutex<HashMap<IpAddr, usize>>>);

/// One connection counted against its address, until dropped.
struct Counted {
    open: PerAddress,
    ip: IpAddr,
}

impl PerAddress {
    /// Counts a connection from `ip`, unless it already holds `most`.
    fn enter(&self, ip: IpAddr, most: usize) -> Option<Counted> {
        let mut open = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let n = open.entry(ip).or_insert(0);
        if *n >= most {
            return None;
        }
        *n += 1;
        Some(Counted {
            open: self.clone(),
            ip,
        })
    }
}

impl Drop for Counted {
    fn drop(&mut self) {
        let mut open = self.open.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(n) = open.get_mut(&self.ip) {
            *n -= 1;
            if *n == 0 {
                open.remove(&self.ip);
            }
        }
    }
}

/// Answers a connection over its address's limit with 503 and closes it, reading what
/// the client sends for up to a second first so that it reads the answer instead of a
/// reset.
async fn refuse(mut stream: TcpStream, most: usize) {
    let body = format!(
        r#"{{"type":"about:blank","title":"Service Unavailable","status":503,"detail":"this address already holds {most} open connections, the most one client may (--max-connections-per-ip); close one or retry after 1 s"}}"#
    );
    let answer = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/problem+json\r\nretry-after: 1\r\nconnection: close\r\ncontent-length: {}\r\n\r\n{body}",
        body.len()
    );
    let mut head = [0u8; 4096];
    let _ = tokio::time::timeout(Duration::from_millis(200), stream.read(&mut head)).await;
    if stream.write_all(answer.as_bytes()).await.is_ok() {
        let _ = stream.shutdown().await;
        let _ = tokio::time::timeout(Duration::from_secs(1), async {
            while matches!(stream.read(&mut head).await, Ok(n) if n > 0) {}
        })
        .await;
    }
}

impl ConnectionLimits {
    /// A connection limit that leaves room under the process's open-file limit for the
    /// database, the log and the files of uploads: the soft limit less 64, at most 4096,
    /// at least 16 (1024 where the limit cannot be read).
    pub fn default_max_connections() -> usize {
        open_file_limit()
            .map_or(1024, |limit| limit.saturating_sub(64) as usize)
            .clamp(16, 4096)
    }
}

/// The soft limit on open files (`ulimit -n`).
#[cfg(unix)]
fn open_file_limit() -> Option<u64> {
    let mut limit = libc::rlimit {
        rlim_cur: 0,
        rlim_max: 0,
    };
    // SAFETY: getrlimit only writes the struct it is given, which lives on this stack.
    let ok = unsafe { libc::getrlimit(libc::RLIMIT_NOFILE, &mut limit) } == 0;
    // rlim_t is u64 on Linux but not on every unix.
    #[allow(clippy::unnecessary_cast)]
    let soft = limit.rlim_cur as u64;
    (ok && limit.rlim_cur != libc::RLIM_INFINITY).then_some(soft)
}

#[cfg(not(unix))]
fn open_file_limit() -> Option<u64> {
    None
}

/// Serves `app` on `listener` until `shutdown` resolves, then stops accepting and lets
/// open connections finish the request they are in (those that do not, such as event
/// streams, are left to the caller's timeout).
pub async fn serve(
    listener: TcpListener,
    app: Router,
    limits: ConnectionLimits,
    shutdown: impl Future<Output = ()>,
) {
    let mut http = hyper::server::conn::http1::Builder::new();
    // Room beyond the limits `api::head_limits` answers with a problem document: hyper
    // answers what exceeds its own buffers with a bare status.
    http.timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .max_buf_size(1 << 20)
        .max_headers(4 * super::api::MAX_HEADER_FIELDS);
    let slots = Arc::new(Semaphore::new(limits.max_connections.max(1)));
    let per_address = PerAddress::default();
    let per_ip = limits.max_connections_per_ip.max(1);
    let graceful = GracefulShutdown::new();
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        // A slot first: while every one is taken, connections stay in the backlog.
        let slot = tokio::select! {
            slot = slots.clone().acquire_owned() => match slot {
                Ok(slot) => slot,
                Err(_) => break,
            },
            () = &mut shutdown => break,
        };
        let (stream, peer) = tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(e) => {
                    // Out of file descriptors or a connection reset before it was
                    // accepted: wait a moment instead of spinning on the error.
                    tracing::warn!(error = %e, "accept failed");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            () = &mut shutdown => break,
        };
        let _ = stream.set_nodelay(true);
        let Some(counted) = per_address.enter(peer.ip(), per_ip) else {
            tracing::debug!(peer = %peer.ip(), "connection over the per-address limit refused");
            tokio::spawn(async move {
                refuse(stream, per_ip).await;
                drop(slot);
            });
            continue;
        };
        let service = TowerToHyperService::new(app.clone().map_request(
            |r: axum::http::Request<hyper::body::Incoming>| r.map(axum::body::Body::new),
        ));
        let connection = graceful.watch(http.serve_connection(TokioIo::new(stream), service));
        tokio::spawn(async move {
            if let Err(e) = connection.await {
                tracing::debug!(error = %e, "connection ended with an error");
            }
            drop(counted);
            drop(slot);
        });
    }
    drop(listener);
    graceful.shutdown().await;
}
