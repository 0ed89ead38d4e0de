//! The HTTP side: the page and its assets (embedded: the operator installs nothing and it
//! works offline) and `/ws`, the feed. GET routes only: nothing a browser sends reaches
//! Zenoh or the vehicle.
//!
//! One task per page: it starts with the snapshot and each vehicle's run so far
//! ([`crate::history`]), then forwards the broadcast. A page
//! that reads too slowly falls behind in its own receiver only; when the broadcast has
//! overwritten frames it had not taken, they are counted as its drops, and it gets a fresh
//! snapshot so that what it shows of aliveness is right again.

use std::time::Duration;

use anyhow::Result;
use axum::extract::ws::{Message, Utf8Bytes, WebSocket, WebSocketUpgrade};
use axum::extract::{Path, State};
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use tokio::sync::broadcast::error::RecvError;

use crate::clients::{Clients, Seat};
use crate::hub::Hub;

const INDEX: &str = include_str!("../assets/index.html");
const APP_JS: &str = include_str!("../assets/app.js");
const STYLE: &str = include_str!("../assets/style.css");
const UPLOT_JS: &str = include_str!("../assets/uPlot.iife.min.js");
const UPLOT_CSS: &str = include_str!("../assets/uPlot.min.css");
const UPLOT_LICENSE: &str = include_str!("../assets/uPlot.LICENSE");

/// How often a page is told its own counts (drops, frames).
const CLIENT_EVERY: Duration = Duration::from_millis(500);

fn asset(kind: &'static str, body: &'static str) -> impl IntoResponse {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-cache"),
        ],
        body,
    )
}

/// What the routes share: the feed, the seats, the runs folder.
#[derive(Clone)]
pub struct Shared {
    pub hub: Hub,
    pub clients: Clients,
    pub runs: Option<std::sync::Arc<std::path::Path>>,
}

pub fn router(shared: Shared) -> Router {
    Router::new()
        .route(
            "/",
            get(|| async { asset("text/html; charset=utf-8", INDEX) }),
        )
        .route(
            "/app.js",
            get(|| async { asset("text/javascript", APP_JS) }),
        )
        .route("/style.css", get(|| async { asset("text/css", STYLE) }))
        .route(
            "/uPlot.iife.min.js",
            get(|| async { asset("text/javascript", UPLOT_JS) }),
        )
        .route(
            "/uPlot.min.css",
            get(|| async { asset("text/css", UPLOT_CSS) }),
        )
        .route(
            "/uPlot.LICENSE",
            get(|| async { asset("text/plain", UPLOT_LICENSE) }),
        )
        .route(
            "/register_service",
            get(|| async {
                let body =
                    serde_json::to_string(&crate::register::REGISTRATION).unwrap_or_default();
                ([(header::CONTENT_TYPE, "application/json")], body)
            }),
        )
        .route(
            "/runs",
            get(|State(s): State<Shared>| async move { crate::runs::page(s.runs.as_deref()) }),
        )
        .route(
            "/runs/{file}",
            get(
                |State(s): State<Shared>, Path(file): Path<String>| async move {
                    crate::runs::tarball(s.runs.as_deref(), &file)
                },
            ),
        )
        .route("/ws", get(ws))
        .with_state(shared)
}

pub async fn serve(listener: tokio::net::TcpListener, shared: Shared) -> Result<()> {
    use axum::serve::ListenerExt;
    // Each frame out at once: with Nagle a small frame waits for the page's delayed ACK
    // (measured: the publish-to-frame delay's median went from 12 to 35 ms with 5 pages).
    let listener = listener.tap_io(|tcp| {
        let _ = tcp.set_nodelay(true);
    });
    axum::serve(listener, router(shared)).await?;
    Ok(())
}

/// A page's WebSocket, if there is a seat for it ([`Clients`]); else 503 and why.
async fn ws(up: WebSocketUpgrade, State(Shared { hub, clients, .. }): State<Shared>) -> Response {
    let Some(seat) = clients.enter() else {
        return (
            StatusCode::SERVICE_UNAVAILABLE,
            format!(
                "auv dashboard: {} pages are open, the most it serves (--max-clients); close one or raise the limit\n",
                clients.max()
            ),
        )
            .into_response();
    };
    up.on_upgrade(move |socket| client(socket, hub, seat))
}

async fn client(mut socket: WebSocket, hub: Hub, _seat: Seat) {
    // Subscribe before reading the snapshot: nothing falls between the two.
    let mut rx = hub.frames.subscribe();
    let snapshot = hub.snapshot.borrow().clone();
    if socket.send(Message::Text(snapshot)).await.is_err() {
        return;
    }
    // Then each vehicle's run so far: copied under the lock, serialized off it.
    let history = hub.history.clone();
    let runs = tokio::task::spawn_blocking(move || {
        let views = history.lock().map(|h| h.views()).unwrap_or_default();
        views
            .into_iter()
            .map(|(id, view)| {
                let id = serde_json::to_string(&id).unwrap_or_default();
                let run = serde_json::to_string(&view).unwrap_or_default();
                Utf8Bytes::from(format!(
                    r#"{{"type":"history","vehicle":{id},"run":{run}}}"#
                ))
            })
            .collect::<Vec<_>>()
    })
    .await
    .unwrap_or_default();
    for run in runs {
        if socket.send(Message::Text(run)).await.is_err() {
            return;
        }
    }
    let (mut drops, mut frames) = (0u64, 0u64);
    let mut tick = tokio::time::interval(CLIENT_EVERY);
    loop {
        let out = tokio::select! {
            m = socket.recv() => match m {
                // Whatever a page says is read and dropped: the feed takes no command.
                Some(Ok(Message::Close(_))) | None | Some(Err(_)) => return,
                Some(Ok(_)) => continue,
            },
            f = rx.recv() => match f {
                Ok(f) => f,
                Err(RecvError::Lagged(n)) => {
                    drops += n;
                    hub.snapshot.borrow().clone()
                }
                Err(RecvError::Closed) => return,
            },
            _ = tick.tick() => Utf8Bytes::from(
                serde_json::json!({"type": "client", "drops": drops, "frames": frames}).to_string(),
            ),
        };
        frames += 1;
        if socket.send(Message::Text(out)).await.is_err() {
            return;
        }
    }
}
