//! Connections: the accept loop, its timeouts and its cap.
//!
//! Not a part of the paper. `axum::serve` keeps every connection for as long
//! as the peer likes, so the viewer drives hyper's HTTP/1 connections itself:
//! - a request's head must arrive within [`Limits::header_timeout`] (hyper's
//!   `header_read_timeout`; it also ends a silent socket and an idle
//!   keep-alive connection);
//! - at most [`Limits::max_connections`] are served at once, WebSockets
//!   included: the permit travels inside the socket, so it is held until a
//!   tab's WebSocket closes. Past the cap a connection is answered `503` (up
//!   to as many again, under the same header timeout); past both, closed.
//!
//! WebSocket idleness (pings) and the cap on tabs are in [`crate::session`].

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::Body;
use axum::http::{header, Response, StatusCode};
use axum::Router;
use hyper::server::conn::http1;
use hyper_util::rt::{TokioIo, TokioTimer};
use hyper_util::service::TowerToHyperService;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// How long and how many; the defaults suit one user with a few tabs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    /// A request's head (request line and headers) must arrive within this,
    /// counted from the connection's start or the previous response.
    pub header_timeout: Duration,
    /// A tab that answers no ping for this long, or takes this long to take
    /// one message, is dropped; pings go out at a third of it.
    pub idle_timeout: Duration,
    /// Connections served at once (HTTP keep-alive and WebSockets).
    pub max_connections: usize,
    /// WebSockets (tabs) at once; more are closed with code 1013 and a reason.
    pub max_tabs: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            header_timeout: Duration::from_secs(10),
            idle_timeout: Duration::from_secs(60),
            // A browser opens up to 6 connections per host; 64 leaves room
            // for several tabs and windows.
            max_connections: 64,
            max_tabs: 16,
        }
    }
}

impl Limits {
    /// Zero would refuse everything (or, for the idle timeout, ping without pause).
    pub fn check(&self) -> Result<(), &'static str> {
        if self.header_timeout.is_zero() || self.idle_timeout < Duration::from_millis(3) {
            return Err("the header and idle timeouts must be positive");
        }
        if self.max_connections == 0 || self.max_tabs == 0 {
            return Err("at least one connection and one tab must be allowed");
        }
        Ok(())
    }
}

/// Serves `app` on `listener` until `shutdown` completes.
pub(crate) async fn serve(listener: TcpListener, app: Router, limits: Limits, shutdown: impl Future<Output = ()>) {
    let served = Arc::new(Semaphore::new(limits.max_connections));
    let refused = Arc::new(Semaphore::new(limits.max_connections));
    let mut http = http1::Builder::new();
    http.timer(TokioTimer::new()).header_read_timeout(limits.header_timeout);
    let mut shutdown = std::pin::pin!(shutdown);
    loop {
        let stream = tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, _)) => stream,
                // Out of file descriptors, or a connection reset before it
                // was accepted: wait a little rather than spin.
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
            _ = &mut shutdown => return,
        };
        // Frames are written whole; don't hold back their last segment.
        let _ = stream.set_nodelay(true);
        if let Ok(permit) = served.clone().try_acquire_owned() {
            let io = TokioIo::new(Counted { stream, _permit: permit });
            let conn = http.serve_connection(io, TowerToHyperService::new(app.clone())).with_upgrades();
            tokio::spawn(async move {
                let _ = conn.await;
            });
        } else if let Ok(permit) = refused.clone().try_acquire_owned() {
            let io = TokioIo::new(Counted { stream, _permit: permit });
            let max = limits.max_connections;
            let conn = http.serve_connection(
                io,
                hyper::service::service_fn(move |_| async move { Ok::<_, io::Error>(busy(max)) }),
            );
            tokio::spawn(async move {
                let _ = conn.await;
            });
        }
        // Else the stream drops here and the kernel closes it.
    }
}

/// The answer past the connection cap.
fn busy(max: usize) -> Response<Body> {
    let mut res = Response::new(Body::from(format!(
        "brickcast view is serving its limit of {max} connections; close a tab or try again later\n"
    )));
    *res.status_mut() = StatusCode::SERVICE_UNAVAILABLE;
    let h = res.headers_mut();
    h.insert(header::CONNECTION, header::HeaderValue::from_static("close"));
    h.insert(header::RETRY_AFTER, header::HeaderValue::from_static("5"));
    h.insert(header::CONTENT_TYPE, header::HeaderValue::from_static("text/plain; charset=utf-8"));
    res
}

/// A socket that holds its place under the cap until it is dropped, also
/// after hyper hands it over to a WebSocket.
struct Counted {
    stream: TcpStream,
    _permit: OwnedSemaphorePermit,
}

impl AsyncRead for Counted {
    fn poll_read(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &mut ReadBuf<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_read(cx, buf)
    }
}

impl AsyncWrite for Counted {
    fn poll_write(self: Pin<&mut Self>, cx: &mut Context<'_>, buf: &[u8]) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write(cx, buf)
    }

    fn poll_write_vectored(self: Pin<&mut Self>, cx: &mut Context<'_>, bufs: &[io::IoSlice<'_>]) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_shutdown(cx)
    }
}
