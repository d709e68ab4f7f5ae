//! `tellegen dashboard`: the live web dashboard. A read-only Zenoh peer feeds a [`View`]; every
//! `1 / rate_hz` a [`Frame`](crate::frame::Frame) (JSON) is made from it and pushed to every browser over server-sent
//! events. The page (`dashboards/web/`, embedded in the binary, no external assets) draws the plots,
//! the arm and the tables itself on canvas.
//!
//! Routes, all `GET` (the server has no route that takes input, and the page has no controls):
//! * `/`, `/app.js`, `/style.css`: the page;
//! * `/events`: `text/event-stream`, one `data:` line of frame JSON per frame;
//! * `/frame`: the latest frame as `application/json` (scripts, `curl`).
//!
//! Frames keep coming while the set is silent, so the page tells "the set is silent" (frames
//! say so: `live: false`, `peers: 0`) from "the dashboard is unreachable" (no frames; the
//! browser's `EventSource` retries by itself). When the set comes back, Zenoh reconnects to the
//! `connect` endpoints and the frames turn live again.

use std::convert::Infallible;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use axum::Router;
use axum::http::header;
use axum::response::sse::{Event, Sse};
use axum::response::{Html, IntoResponse};
use axum::routing::get;
use tellegen_dynamics::Model;
use tellegen_transport::ZenohConfig;
use tokio::sync::watch;

use crate::error::{Error, Result};
use crate::frame::Framer;
use crate::listen::Feed;
use crate::view::View;

const INDEX: &str = include_str!("../web/index.html");
const APP_JS: &str = include_str!("../web/app.js");
const STYLE_CSS: &str = include_str!("../web/style.css");

/// What `tellegen dashboard` shows, and where it serves it.
#[derive(Debug, Clone)]
pub struct DashboardConfig {
    /// The session on the set (read-only: the `monitor` identity of a secured set).
    pub zenoh: ZenohConfig,
    /// Key expressions to show (a monitor's: no command keys but the torque commands, which
    /// it subscribes to and never publishes).
    pub keys: Vec<String>,
    /// Liveliness keys of the processes to show.
    pub tokens: String,
    /// The robot's model (the pose, the predicted torques).
    pub model: Model,
    /// Where the HTTP server listens.
    pub http: SocketAddr,
    /// Frames per second.
    pub rate_hz: f64,
}

/// What a dashboard did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DashboardReport {
    /// Frames sent (to every browser together).
    pub frames: u64,
    /// Event streams opened by browsers.
    pub clients: u64,
}

fn router(frames: watch::Receiver<Arc<str>>, clients: Arc<AtomicU64>) -> Router {
    let latest = frames.clone();
    Router::new()
        .route("/", get(|| async { Html(INDEX) }))
        .route(
            "/app.js",
            get(|| async { ([(header::CONTENT_TYPE, "text/javascript")], APP_JS) }),
        )
        .route(
            "/style.css",
            get(|| async { ([(header::CONTENT_TYPE, "text/css")], STYLE_CSS) }),
        )
        .route(
            "/frame",
            get(move || {
                let json = latest.borrow().to_string();
                async move { ([(header::CONTENT_TYPE, "application/json")], json) }
            }),
        )
        .route(
            "/events",
            get(move || {
                clients.fetch_add(1, Ordering::Relaxed);
                let mut rx = frames.clone();
                // a new browser gets the latest frame at once
                rx.mark_changed();
                let stream = futures_util::stream::unfold(rx, |mut rx| async move {
                    // ends when the dashboard stops (the sender goes)
                    rx.changed().await.ok()?;
                    let json = rx.borrow_and_update().clone();
                    Some((Ok::<_, Infallible>(Event::default().data(&*json)), rx))
                });
                async move { Sse::new(stream).into_response() }
            }),
        )
}

/// Serves the dashboard until `shutdown`; `ready` gets the HTTP address once it listens and the
/// Zenoh session is subscribed.
pub async fn run(
    config: DashboardConfig,
    ready: impl FnOnce(SocketAddr),
    shutdown: impl Future<Output = ()>,
) -> Result<DashboardReport> {
    let http_error = |addr| move |source| Error::Http { addr, source };
    let http = tokio::net::TcpListener::bind(config.http)
        .await
        .map_err(http_error(config.http))?;
    let addr = http.local_addr().map_err(http_error(config.http))?;
    let mut feed = Feed::open(&config.zenoh, &config.keys, &config.tokens).await?;
    let mut view = View::default();
    let mut framer = Framer::new(config.model);
    let json = |f: &crate::frame::Frame| -> Arc<str> {
        serde_json::to_string(f)
            .expect("frames are plain data")
            .into()
    };
    let (tx, rx) = watch::channel(json(&framer.frame(&view, Instant::now(), 0)));
    let clients = Arc::new(AtomicU64::new(0));
    let (stop_server, stopped) = tokio::sync::oneshot::channel::<()>();
    let server = tokio::spawn(
        axum::serve(http, router(rx, clients.clone()))
            .with_graceful_shutdown(async move {
                let _ = stopped.await;
            })
            .into_future(),
    );
    ready(addr);
    let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / config.rate_hz));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut report = DashboardReport::default();
    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            () = &mut shutdown => break,
            _ = tick.tick() => {}
        }
        feed.drain(&mut view);
        let peers = feed.listener.session.info().peers_zid().await.count();
        tx.send_replace(json(&framer.frame(&view, Instant::now(), peers)));
        report.frames += 1;
    }
    // the event streams end with the sender, then the server stops
    drop(tx);
    let _ = stop_server.send(());
    server
        .await
        .map_err(|e| http_error(addr)(std::io::Error::other(e)))?
        .map_err(http_error(addr))?;
    feed.listener.close().await?;
    report.clients = clients.load(Ordering::Relaxed);
    Ok(report)
}
