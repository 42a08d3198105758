//! The viewer over real sockets: HTTP routes, and WebSocket sessions driven
//! by a tokio-tungstenite client (frames, errors, coalescing, refinement,
//! stills, several clients at once); timeouts, caps, host checks and the
//! access token, on raw sockets where a client must misbehave.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use brickcast_core::phantom::phantom;
use brickcast_core::BlendMode;
use brickcast_server::encode::Buffers;
use brickcast_server::pacing::{CostClass, Pacer};
use brickcast_server::session::PREVIEW_ABOVE;
use brickcast_server::{Access, Limits, Source, Token, Viewer, ViewerConfig};
use futures_util::{SinkExt, StreamExt};
use serde_json::{json, Value};
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::client::IntoClientRequest;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

type Ws = WebSocketStream<MaybeTlsStream<TcpStream>>;

const WAIT: Duration = Duration::from_secs(20);

/// A viewer of a small phantom on an ephemeral loopback port.
async fn start(target_fps: f64) -> SocketAddr {
    let config = ViewerConfig {
        target_fps,
        ..Default::default()
    };
    start_with(config, Access::Open).await.0
}

/// Like [`start`], with its configuration and access; the viewer is kept
/// for a look at its buffers.
async fn start_with(config: ViewerConfig, access: Access) -> (SocketAddr, Viewer) {
    let volume = phantom([48, 48, 48]).unwrap();
    let source = Source {
        name: "phantom".into(),
        modality: Some("CT".into()),
        description: None,
        warnings: vec![],
    };
    let viewer = Viewer::new(&volume, source, config).unwrap().with_access(access);
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(viewer.clone().run(listener, std::future::pending()));
    (addr, viewer)
}

fn limits(l: Limits) -> ViewerConfig {
    ViewerConfig {
        limits: l,
        ..Default::default()
    }
}

async fn connect(addr: SocketAddr) -> Ws {
    tokio_tungstenite::connect_async(format!("ws://{addr}/ws")).await.unwrap().0
}

async fn send(ws: &mut Ws, v: Value) {
    ws.send(Message::text(v.to_string())).await.unwrap();
}

/// What the server said.
#[derive(Debug)]
enum Reply {
    Image(Value, Vec<u8>),
    Error(Value),
    Closed(Option<u16>),
}

async fn next(ws: &mut Ws) -> Reply {
    loop {
        let msg = tokio::time::timeout(WAIT, ws.next()).await.expect("reply in time");
        match msg {
            Some(Ok(Message::Binary(b))) => {
                let n = u32::from_le_bytes(b[..4].try_into().unwrap()) as usize;
                let header: Value = serde_json::from_slice(&b[4..4 + n]).unwrap();
                return Reply::Image(header, b[4 + n..].to_vec());
            }
            Some(Ok(Message::Text(t))) => return Reply::Error(serde_json::from_str(&t).unwrap()),
            Some(Ok(Message::Close(c))) => return Reply::Closed(c.map(|c| c.code.into())),
            Some(Ok(_)) => continue,
            Some(Err(_)) | None => return Reply::Closed(None),
        }
    }
}

async fn image(ws: &mut Ws) -> (Value, Vec<u8>) {
    match next(ws).await {
        Reply::Image(h, b) => (h, b),
        other => panic!("expected an image, got {other:?}"),
    }
}

/// The next full-quality image, skipping cut frames (previews, drags).
async fn full_image(ws: &mut Ws) -> (Value, Vec<u8>) {
    loop {
        let (h, b) = image(ws).await;
        if h["interactive"] == false {
            return (h, b);
        }
    }
}

async fn error(ws: &mut Ws) -> String {
    match next(ws).await {
        Reply::Error(v) => {
            assert_eq!(v["type"], "error");
            v["message"].as_str().unwrap().to_string()
        }
        other => panic!("expected an error, got {other:?}"),
    }
}

/// Nothing arrives within `ms`.
async fn quiet(ws: &mut Ws, ms: u64) -> bool {
    tokio::time::timeout(Duration::from_millis(ms), ws.next()).await.is_err()
}

/// A raw HTTP/1.1 GET: status and body.
async fn get(addr: SocketAddr, path: &str, host: &str) -> (u16, String) {
    let (status, _, body) = raw(addr, &format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n")).await;
    (status, body)
}

/// Sends `request` as is: status, head and body of the answer.
async fn raw(addr: SocketAddr, request: &str) -> (u16, String, String) {
    let mut s = TcpStream::connect(addr).await.unwrap();
    s.write_all(request.as_bytes()).await.unwrap();
    let mut out = Vec::new();
    tokio::time::timeout(WAIT, s.read_to_end(&mut out))
        .await
        .expect("answer in time")
        .unwrap();
    let text = String::from_utf8_lossy(&out).to_string();
    let status = text.split(' ').nth(1).unwrap().parse().unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    (status, head.to_string(), body.to_string())
}

/// Reads until the server closes `s`; when that was, since `t`.
async fn until_closed(s: &mut TcpStream, t: std::time::Instant) -> Duration {
    let mut buf = [0u8; 4096];
    loop {
        match tokio::time::timeout(WAIT, s.read(&mut buf)).await.expect("closed in time") {
            Ok(0) | Err(_) => return t.elapsed(),
            Ok(_) => {}
        }
    }
}

fn is_jpeg(b: &[u8]) -> bool {
    b.len() > 100 && b[..3] == [0xFF, 0xD8, 0xFF] && b[b.len() - 2..] == [0xFF, 0xD9]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn http_serves_the_page_info_and_presets_and_nothing_else() {
    let addr = start(20.0).await;
    let host = addr.to_string();
    let (status, page) = get(addr, "/", &host).await;
    assert_eq!(status, 200);
    assert!(page.contains("/app.js"));
    assert_eq!(get(addr, "/app.js", &host).await.0, 200);
    let (status, info) = get(addr, "/api/info", &host).await;
    assert_eq!(status, 200);
    let info: Value = serde_json::from_str(&info).unwrap();
    assert_eq!(info["dims"], json!([48, 48, 48]));
    assert_eq!(info["modality"], "CT");
    assert_eq!(info["default_preset"], "bone");
    assert_eq!(
        info["default_presets"],
        json!({"composite": "bone", "mip": "ct-gray", "minip": "ct-gray", "average": "ct-gray"})
    );
    let counts = info["histogram"]["counts"].as_array().unwrap();
    assert_eq!(counts.len(), 256);
    assert_eq!(counts.iter().map(|c| c.as_u64().unwrap()).sum::<u64>(), 48 * 48 * 48);
    let (status, presets) = get(addr, "/api/presets", &host).await;
    assert_eq!(status, 200);
    let presets: Value = serde_json::from_str(&presets).unwrap();
    assert!(presets
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["name"] == "bone" && p["tf"]["opacities"].is_array()));
    // No file system behind the routes.
    for path in [
        "/etc/passwd",
        "/../Cargo.toml",
        "/web/index.html",
        "/%2e%2e/Cargo.toml",
        "/api/../../Cargo.toml",
    ] {
        assert_eq!(get(addr, path, &host).await.0, 404, "{path}");
    }
    // A name that is not loopback (DNS rebinding) is refused.
    assert_eq!(get(addr, "/api/info", &format!("evil.example:{}", addr.port())).await.0, 403);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_update_gets_a_jpeg_frame_of_the_asked_size() {
    let addr = start(20.0).await;
    let mut ws = connect(addr).await;
    send(
        &mut ws,
        json!({"type": "update", "seq": 5, "size": [96, 64], "view": {"azimuth": 30}}),
    )
    .await;
    let (h, jpeg) = full_image(&mut ws).await;
    assert_eq!(h["type"], "frame");
    assert_eq!(h["mime"], "image/jpeg");
    assert_eq!(
        (h["seq"].as_u64(), h["width"].as_u64(), h["height"].as_u64()),
        (Some(5), Some(96), Some(64))
    );
    assert_eq!(h["interactive"], false);
    assert!(h["render_ms"].as_f64().unwrap() > 0.0);
    assert!(is_jpeg(&jpeg), "{} bytes", jpeg.len());
    // The trackball's explicit orientation and pan are accepted too.
    let r = [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
    send(
        &mut ws,
        json!({"type": "update", "seq": 6, "view": {"orientation": r, "pan": [0.1, 0.0], "zoom": 1.5}}),
    )
    .await;
    let (h, jpeg2) = full_image(&mut ws).await;
    assert_eq!(h["seq"], 6);
    assert_ne!(jpeg, jpeg2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_messages_get_an_error_and_the_connection_and_other_clients_stay_up() {
    let addr = start(20.0).await;
    let mut a = connect(addr).await;
    let mut b = connect(addr).await;
    send(&mut b, json!({"type": "update", "seq": 1, "size": [64, 64]})).await;
    full_image(&mut b).await;

    for (bad, want) in [
        (json!({"type": "update", "seq": 2, "bogus": true}).to_string(), "unknown field"),
        (json!({"type": "update", "seq": 3, "size": [5000, 64]}).to_string(), "size"),
        (json!({"type": "update", "seq": 4, "size": [64, 1e9]}).to_string(), "bad message"),
        (r#"{"type": "update", "seq": 5, "view": {"zoom": NaN}}"#.to_string(), "bad message"),
        (r#"{"type": "update", "seq": 6, "view": {"azimuth": 1e999}}"#.to_string(), ""),
        (
            json!({"type": "update", "seq": 7, "render": {"sample_distance": 1e-6}}).to_string(),
            "sample_distance",
        ),
        (
            json!({"type": "update", "seq": 8, "render": {"sample_distance": 1e6}}).to_string(),
            "sample_distance",
        ),
        (
            json!({"type": "update", "seq": 9, "tf": {"colors": [], "opacities": [[0, 1]]}}).to_string(),
            "transfer function",
        ),
        (json!({"type": "still", "size": [0, 0]}).to_string(), "size"),
        (json!({"type": "explode"}).to_string(), "unknown variant"),
        ("{".to_string(), "bad message"),
        (
            format!(r#"{{"type": "update", "pad": "{}"}}"#, "x".repeat(100_000)),
            "over the limit",
        ),
    ] {
        a.send(Message::text(bad.clone())).await.unwrap();
        let e = error(&mut a).await;
        assert!(e.contains(want), "{bad:.80}: {e}");
    }
    a.send(Message::binary(vec![1, 2, 3])).await.unwrap();
    assert!(error(&mut a).await.contains("binary"));
    // The rejected updates changed nothing: a good one renders the old size.
    send(&mut a, json!({"type": "update", "seq": 10, "view": {"zoom": 2}})).await;
    let (h, _) = full_image(&mut a).await;
    assert_eq!((h["seq"].as_u64(), h["width"].as_u64()), (Some(10), Some(512)));

    // Far over the limit: that connection is closed (1009), the other one goes on.
    a.send(Message::text("x".repeat(4 << 20))).await.ok();
    match next(&mut a).await {
        Reply::Closed(code) => assert!(code.is_none() || code == Some(1009), "{code:?}"),
        other => panic!("expected the connection to close, got {other:?}"),
    }
    send(&mut b, json!({"type": "update", "seq": 2, "view": {"azimuth": 90}})).await;
    let (h, jpeg) = full_image(&mut b).await;
    assert_eq!(h["seq"], 2);
    assert!(is_jpeg(&jpeg));
    // And new clients are still served.
    let mut c = connect(addr).await;
    send(&mut c, json!({"type": "update", "size": [32, 32]})).await;
    assert_eq!(full_image(&mut c).await.0["width"], 32);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_burst_of_100_updates_gives_far_fewer_frames_and_the_last_shows_the_last_update() {
    let addr = start(20.0).await;
    let mut ws = connect(addr).await;
    let last = |i: u64| json!({"type": "update", "seq": i, "size": [256, 256], "view": {"azimuth": i as f64 * 3.6, "elevation": 10}});
    for i in 1..=100 {
        send(&mut ws, last(i)).await;
    }
    let mut frames = 0;
    let final_jpeg = loop {
        let (h, jpeg) = image(&mut ws).await;
        frames += 1;
        if h["seq"] == 100 && h["interactive"] == false {
            break jpeg;
        }
    };
    assert!(frames <= 20, "{frames} frames for 100 updates");
    assert!(quiet(&mut ws, 400).await, "no stale frame after the last one");
    // The last frame is exactly the last update's image (rendering and
    // encoding are deterministic): compare with a fresh tab that sent only it.
    let mut fresh = connect(addr).await;
    send(&mut fresh, last(100)).await;
    let (_, want) = full_image(&mut fresh).await;
    assert!(final_jpeg == want, "the last frame shows the last update");
    eprintln!("burst: 100 updates → {frames} frames");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn interactive_frames_are_cut_then_refined_when_input_stops() {
    // A target of 500 fps: every interactive frame is cut.
    let addr = start(500.0).await;
    let mut ws = connect(addr).await;
    send(&mut ws, json!({"type": "update", "seq": 1, "size": [256, 256]})).await;
    let (full, _) = full_image(&mut ws).await;
    assert_eq!(full["width"], 256);
    send(
        &mut ws,
        json!({"type": "update", "seq": 2, "interactive": true, "view": {"azimuth": 10}}),
    )
    .await;
    let (h, jpeg) = image(&mut ws).await;
    assert!(is_jpeg(&jpeg));
    assert_eq!(h["interactive"], true);
    assert!(h["width"].as_u64().unwrap() < 256, "{h}");
    assert_eq!(h["full_width"], 256);
    // No more input: the full-quality frame follows by itself.
    let (h, _) = image(&mut ws).await;
    assert_eq!(
        (h["interactive"].as_bool(), h["width"].as_u64(), h["seq"].as_u64()),
        (Some(false), Some(256), Some(2))
    );
    // `interactive: false` asks for full quality at once.
    send(
        &mut ws,
        json!({"type": "update", "seq": 3, "interactive": true, "view": {"azimuth": 20}}),
    )
    .await;
    send(
        &mut ws,
        json!({"type": "update", "seq": 4, "interactive": false, "view": {"azimuth": 20}}),
    )
    .await;
    let (h, _) = full_image(&mut ws).await;
    assert_eq!((h["seq"].as_u64(), h["width"].as_u64()), (Some(4), Some(256)));
}

/// What the server's pacer made of the frames in `headers` (their reported
/// sizes, sample distances and times, as `Tab::finish` feeds them).
fn pacer_after(class: CostClass, headers: &[&Value]) -> Pacer {
    let mut pacer = Pacer::new(20.0);
    for h in headers {
        let n = |k: &str| h[k].as_f64().unwrap();
        let ms = n("render_ms") + n("encode_ms");
        pacer.observe(class, n("width") as usize, n("height") as usize, n("sample_distance"), ms);
    }
    pacer
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_full_frame_is_preceded_by_a_preview() {
    let addr = start(20.0).await;
    let mut ws = connect(addr).await;
    // Nothing measured yet for this blend mode: a cheap cut frame answers first.
    send(
        &mut ws,
        json!({"type": "update", "seq": 1, "size": [200, 120], "render": {"blend": "average"}}),
    )
    .await;
    let (preview, jpeg) = image(&mut ws).await;
    let h = &preview;
    assert_eq!((h["interactive"].as_bool(), h["seq"].as_u64()), (Some(true), Some(1)), "{h}");
    assert!(h["width"].as_u64().unwrap() < 200 && is_jpeg(&jpeg));
    // And the full frame follows at once, without more input.
    let (full, _) = image(&mut ws).await;
    let h = &full;
    assert_eq!(
        (h["interactive"].as_bool(), h["width"].as_u64(), h["seq"].as_u64()),
        (Some(false), Some(200), Some(1))
    );
    // Now the cost is known: the next change renders in full directly,
    // unless the frames so far predict a full one over PREVIEW_ABOVE frame
    // times. That prediction is made from wall time (the preview's, on a
    // loaded machine, made it slow and this test flaky), so each answer is
    // checked against what the rule gives for the times the server reported,
    // until a change is rendered in full directly (at once, on an idle machine).
    // The rule itself is tested with chosen costs in session.rs.
    let class = CostClass {
        blend: BlendMode::Average,
        shading: true,
        labels: None,
    };
    let mut seen = vec![preview, full];
    for seq in 2..12u64 {
        let pacer = pacer_after(class, &seen.iter().collect::<Vec<_>>());
        let predicted = pacer
            .full_ms(class, 200, 120, seen[1]["sample_distance"].as_f64().unwrap())
            .unwrap();
        let slow = predicted > PREVIEW_ABOVE * pacer.target_ms();
        send(&mut ws, json!({"type": "update", "seq": seq, "view": {"azimuth": 45 * seq}})).await;
        let (h, _) = image(&mut ws).await;
        assert_eq!(
            (h["interactive"].as_bool(), h["seq"].as_u64()),
            (Some(slow), Some(seq)),
            "a full frame predicted to take {predicted:.1} ms: {h}"
        );
        if !slow {
            return;
        }
        let (f, _) = image(&mut ws).await;
        assert_eq!((f["interactive"].as_bool(), f["seq"].as_u64()), (Some(false), Some(seq)), "{f}");
        seen.extend([h, f]);
    }
    panic!("every full frame was predicted slow: {seen:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_still_is_a_full_size_png() {
    let addr = start(20.0).await;
    let mut ws = connect(addr).await;
    send(
        &mut ws,
        json!({"type": "update", "seq": 1, "size": [64, 64], "render": {"blend": "mip"}}),
    )
    .await;
    image(&mut ws).await;
    send(&mut ws, json!({"type": "still", "seq": 2, "size": [300, 200]})).await;
    let (h, png) = loop {
        let (h, b) = image(&mut ws).await;
        if h["type"] == "still" {
            break (h, b);
        }
    };
    assert_eq!(h["type"], "still");
    assert_eq!(h["mime"], "image/png");
    assert_eq!(
        (h["width"].as_u64(), h["height"].as_u64(), h["seq"].as_u64()),
        (Some(300), Some(200), Some(2))
    );
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    // PNG IHDR: width and height, big-endian, at bytes 16..24.
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 300);
    assert_eq!(u32::from_be_bytes(png[20..24].try_into().unwrap()), 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_4096_still_of_one_tab_does_not_stall_another_tabs_frames() {
    let addr = start(20.0).await;
    let (mut a, mut b) = (connect(addr).await, connect(addr).await);
    send(&mut a, json!({"type": "update", "size": [64, 64]})).await;
    full_image(&mut a).await;
    send(&mut b, json!({"type": "update", "size": [256, 256]})).await;
    full_image(&mut b).await;
    // Tab a asks for a 4096² still; tab b drags meanwhile: one update per
    // frame, each answered by a frame of that update.
    let t0 = Instant::now();
    send(&mut a, json!({"type": "still", "seq": 1, "size": [4096, 4096]})).await;
    let still = tokio::spawn(async move {
        let (h, png) = image(&mut a).await;
        (h, png, t0.elapsed())
    });
    let mut latencies = Vec::new();
    for seq in 1u64.. {
        if still.is_finished() {
            break;
        }
        let sent = Instant::now();
        let view = json!({"azimuth": seq as f64, "elevation": 10});
        send(&mut b, json!({"type": "update", "seq": seq, "interactive": true, "view": view})).await;
        while image(&mut b).await.0["seq"] != seq {}
        latencies.push(sent.elapsed());
    }
    let (h, png, took) = still.await.unwrap();
    assert_eq!(
        (h["type"].as_str(), h["width"].as_u64(), h["height"].as_u64()),
        (Some("still"), Some(4096), Some(4096))
    );
    assert!(png.starts_with(b"\x89PNG"));
    let mut sorted = latencies.clone();
    sorted.sort();
    let worst = sorted.last().copied().unwrap_or(took);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(took);
    eprintln!(
        "4096² still: {took:?}; meanwhile the other tab got {} frames, worst {worst:?}, median {median:?}",
        latencies.len()
    );
    // Rendered whole, the still held the renderer throughout: the other tab
    // got one frame at most, after waiting nearly all of it. In strips, its
    // frames wait for one strip at a time (the bound is generous: two slow,
    // shared cores).
    assert!(latencies.len() >= 8, "{} frames during a {took:?} still", latencies.len());
    assert!(worst < took / 4, "a frame waited {worst:?} during a {took:?} still");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_clients_at_once_keep_their_own_state() {
    let addr = start(20.0).await;
    let mut a = connect(addr).await;
    let mut b = connect(addr).await;
    for round in 0..3u64 {
        send(
            &mut a,
            json!({"type": "update", "seq": round, "size": [64, 40], "view": {"azimuth": round * 40}}),
        )
        .await;
        send(
            &mut b,
            json!({"type": "update", "seq": 100 + round, "size": [80, 96], "render": {"blend": "mip"}}),
        )
        .await;
        let ((ha, ja), (hb, jb)) = tokio::join!(full_image(&mut a), full_image(&mut b));
        assert_eq!(
            (ha["seq"].as_u64(), ha["width"].as_u64(), ha["height"].as_u64()),
            (Some(round), Some(64), Some(40))
        );
        assert_eq!(
            (hb["seq"].as_u64(), hb["width"].as_u64(), hb["height"].as_u64()),
            (Some(100 + round), Some(80), Some(96))
        );
        assert!(is_jpeg(&ja) && is_jpeg(&jb));
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_sites_page_cannot_open_the_websocket() {
    let addr = start(20.0).await;
    let mut req = format!("ws://{addr}/ws").into_client_request().unwrap();
    req.headers_mut().insert("origin", "http://evil.example".parse().unwrap());
    assert!(tokio_tungstenite::connect_async(req).await.is_err());
    let mut req = format!("ws://{addr}/ws").into_client_request().unwrap();
    req.headers_mut().insert("origin", format!("http://{addr}").parse().unwrap());
    assert!(tokio_tungstenite::connect_async(req).await.is_ok());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_header_socket_and_a_silent_one_are_dropped_after_the_header_timeout() {
    let header_timeout = Duration::from_millis(600);
    let (addr, _) = start_with(
        limits(Limits {
            header_timeout,
            ..Default::default()
        }),
        Access::Open,
    )
    .await;
    let t = std::time::Instant::now();
    let mut slow = TcpStream::connect(addr).await.unwrap();
    slow.write_all(b"GET / HTTP/1.1\r\nHost: 127.").await.unwrap();
    let mut silent = TcpStream::connect(addr).await.unwrap();
    for s in [&mut slow, &mut silent] {
        let took = until_closed(s, t).await;
        assert!(took >= header_timeout / 2 && took < 5 * header_timeout, "{took:?}");
    }
    // A keep-alive connection idle after its answer goes the same way.
    let mut idle = TcpStream::connect(addr).await.unwrap();
    idle.write_all(format!("GET /api/info HTTP/1.1\r\nHost: {addr}\r\n\r\n").as_bytes())
        .await
        .unwrap();
    let took = until_closed(&mut idle, std::time::Instant::now()).await;
    assert!(took < 5 * header_timeout, "{took:?}");
    assert_eq!(get(addr, "/", &addr.to_string()).await.0, 200);
}

/// A WebSocket handshake on a raw socket that will answer nothing after it.
async fn mute_websocket(addr: SocketAddr) -> TcpStream {
    let mut s = TcpStream::connect(addr).await.unwrap();
    let req = format!(
        "GET /ws HTTP/1.1\r\nHost: {addr}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n\
         Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n"
    );
    s.write_all(req.as_bytes()).await.unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).await.unwrap();
    assert_eq!(&head, b"HTTP/1.1 101");
    s
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_idle_websocket_that_answers_no_ping_is_dropped_and_a_live_one_stays() {
    let idle_timeout = Duration::from_millis(900);
    let (addr, _) = start_with(
        limits(Limits {
            idle_timeout,
            ..Default::default()
        }),
        Access::Open,
    )
    .await;
    let mut live = connect(addr).await;
    let t = std::time::Instant::now();
    let mut mute = mute_websocket(addr).await;
    let mute = tokio::spawn(async move { until_closed(&mut mute, t).await });
    // tungstenite answers pings while it reads, as browsers do.
    let until = tokio::time::Instant::now() + 3 * idle_timeout;
    let mut pings = 0;
    while let Ok(msg) = tokio::time::timeout_at(until, live.next()).await {
        match msg {
            Some(Ok(Message::Ping(_))) => pings += 1,
            other => panic!("the live tab got {other:?}"),
        }
    }
    assert!(pings >= 3, "{pings} pings");
    let took = mute.await.unwrap();
    assert!(took >= idle_timeout && took < 4 * idle_timeout, "{took:?}");
    send(&mut live, json!({"type": "update", "size": [32, 32]})).await;
    assert_eq!(full_image(&mut live).await.0["width"], 32);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn connections_over_the_cap_get_503_and_tabs_over_theirs_a_close_reason() {
    let cap = Limits {
        max_connections: 3,
        max_tabs: 1,
        ..Default::default()
    };
    let (addr, _) = start_with(limits(cap), Access::Open).await;
    let mut tab = connect(addr).await;
    // A second tab: the socket is served, but the WebSocket is closed with 1013.
    let mut second = connect(addr).await;
    match second.next().await {
        Some(Ok(Message::Close(Some(c)))) => {
            assert_eq!(u16::from(c.code), 1013);
            assert!(c.reason.contains("limit of 1 tabs"), "{}", c.reason);
        }
        other => panic!("expected a close frame, got {other:?}"),
    }
    drop(second);
    let _held: Vec<TcpStream> = vec![TcpStream::connect(addr).await.unwrap(), TcpStream::connect(addr).await.unwrap()];
    let (status, head, body) = raw(addr, &format!("GET / HTTP/1.1\r\nHost: {addr}\r\n\r\n")).await;
    assert_eq!(status, 503, "{head}");
    assert!(head.to_ascii_lowercase().contains("retry-after"), "{head}");
    assert!(body.contains("limit of 3 connections"), "{body}");
    // The tab keeps working under the cap; a place freed is served again.
    send(&mut tab, json!({"type": "update", "size": [32, 32]})).await;
    assert_eq!(full_image(&mut tab).await.0["width"], 32);
    drop(tab);
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert_eq!(get(addr, "/", &addr.to_string()).await.0, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_host_headers_or_an_absolute_uri_naming_a_foreign_host_are_refused() {
    let addr = start(20.0).await;
    let two = format!("GET /api/info HTTP/1.1\r\nHost: {addr}\r\nHost: evil.example\r\nConnection: close\r\n\r\n");
    let (status, _, body) = raw(addr, &two).await;
    assert_eq!(status, 400, "{body}");
    let foreign = format!("GET http://evil.example/api/info HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    let (status, _, body) = raw(addr, &foreign).await;
    assert_eq!(status, 400, "{body}");
    assert!(body.contains("another host"), "{body}");
    // The absolute form naming this server is fine.
    let own = format!("GET http://{addr}/api/info HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n");
    assert_eq!(raw(addr, &own).await.0, 200);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_token_is_required_its_cookie_is_accepted_and_a_wrong_one_refused() {
    let token = "0123456789abcdef-token";
    let (addr, _) = start_with(ViewerConfig::default(), Access::Token(Token::new(token).unwrap())).await;
    let host = addr.to_string();
    for path in [
        "/",
        "/api/info",
        "/app.js",
        "/?token=wrong",
        "/api/info?token=0123456789abcdef-toke",
    ] {
        let (status, body) = get(addr, path, &host).await;
        assert_eq!(status, 403, "{path}");
        assert!(body.contains("token"), "{body}");
        assert!(!body.contains(token), "{body}");
    }
    // The first visit: the cookie is set and the token leaves the address bar.
    let (status, head, _) = raw(
        addr,
        &format!("GET /?token={token} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"),
    )
    .await;
    assert_eq!(status, 303, "{head}");
    let cookie_line = head
        .lines()
        .find(|l| l.to_ascii_lowercase().starts_with("set-cookie:"))
        .expect("a cookie");
    assert!(
        cookie_line.contains("HttpOnly") && cookie_line.contains("SameSite=Strict"),
        "{cookie_line}"
    );
    let cookie = cookie_line.split_once(':').unwrap().1.split(';').next().unwrap().trim().to_string();
    assert_eq!(cookie, format!("brickcast-token-{}={token}", addr.port()));
    let with_cookie = |path: &str| format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nCookie: {cookie}\r\nConnection: close\r\n\r\n");
    assert_eq!(raw(addr, &with_cookie("/")).await.0, 200);
    assert_eq!(raw(addr, &with_cookie("/api/info")).await.0, 200);
    let wrong = with_cookie("/api/info").replace(token, "0123456789abcdef-tokem");
    assert_eq!(raw(addr, &wrong).await.0, 403);
    // The WebSocket: refused without, served with the cookie (as the page sends it).
    assert!(tokio_tungstenite::connect_async(format!("ws://{addr}/ws")).await.is_err());
    let mut req = format!("ws://{addr}/ws").into_client_request().unwrap();
    req.headers_mut().insert("cookie", cookie.parse().unwrap());
    let mut ws = tokio_tungstenite::connect_async(req).await.unwrap().0;
    send(&mut ws, json!({"type": "update", "size": [32, 32]})).await;
    assert_eq!(full_image(&mut ws).await.0["width"], 32);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn buffers_of_a_burst_of_4096_stills_are_handed_back() {
    let (addr, viewer) = start_with(ViewerConfig::default(), Access::Open).await;
    let mut ws = connect(addr).await;
    send(&mut ws, json!({"type": "update", "size": [256, 256]})).await;
    full_image(&mut ws).await;
    // Frames of a drag reuse their buffers.
    let kept = viewer.kept_buffer_bytes();
    assert!(kept >= 256 * 256 * 3, "{kept}");
    for seq in 1..=2 {
        send(&mut ws, json!({"type": "still", "seq": seq, "size": [4096, 4096]})).await;
        let (h, png) = image(&mut ws).await;
        assert_eq!((h["type"].as_str(), h["width"].as_u64()), (Some("still"), Some(4096)));
        assert!(png.starts_with(b"\x89PNG"));
    }
    let kept = viewer.kept_buffer_bytes();
    assert!(kept <= Buffers::MAX_KEPT * Buffers::MAX_KEPT_CAPACITY, "{kept}");
    assert!(kept < 4096 * 4096 * 3, "a still's buffer was kept: {kept} bytes");
}

/// A raw HTTP/1.1 POST of `body` with `extra` header lines: status and body.
async fn post(addr: SocketAddr, path: &str, extra: &str, body: &[u8]) -> (u16, String) {
    let head = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Length: {}\r\n{extra}Connection: close\r\n\r\n",
        body.len()
    );
    let mut request = head.into_bytes();
    request.extend_from_slice(body);
    let (status, _, body) = raw_bytes(addr, &request).await;
    (status, body)
}

/// Like [`raw`], for a request that is not text.
async fn raw_bytes(addr: SocketAddr, request: &[u8]) -> (u16, String, String) {
    let s = TcpStream::connect(addr).await.unwrap();
    let (mut r, mut w) = s.into_split();
    // The server may answer (413) before it has read everything: write on
    // the side, and read the answer whatever becomes of the rest.
    let request = request.to_vec();
    let writer = tokio::spawn(async move {
        let _ = w.write_all(&request).await;
        w
    });
    let mut out = Vec::new();
    let _ = tokio::time::timeout(WAIT, r.read_to_end(&mut out)).await.expect("answer in time");
    drop(writer.await);
    let text = String::from_utf8_lossy(&out).to_string();
    let status = text.split(' ').nth(1).unwrap().parse().unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    (status, head.to_string(), body.to_string())
}

/// A `.vp` file (Slicer's legacy text) with lighting and a gradient opacity.
const VP: &str = "1\n1\n0.9\n0.1\n0.2\n10\n4 0 0 100 1\n4 0 1 255 0.5\n8 0 0 0 0 100 1 1 1\n";

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tf_files_are_imported_and_exported_by_core() {
    let addr = start(20.0).await;
    // A .vp file: read by its extension, with its material.
    let (status, body) = post(addr, "/api/tf/import?name=mine.vp", "", VP.as_bytes()).await;
    assert_eq!(status, 200, "{body}");
    let tf: Value = serde_json::from_str(&body).unwrap();
    assert_eq!(tf["opacities"], json!([[0.0, 0.0], [100.0, 1.0]]));
    assert_eq!(tf["gradient_opacities"], json!([[0.0, 1.0], [255.0, 0.5]]));
    assert_eq!(tf["shading"], true);
    assert_eq!(tf["lighting"]["specular_power"], 10.0);
    // Exported as .vp.json and imported back: the same function.
    let (status, vp_json) = post(addr, "/api/tf/export?format=vp.json&name=mine", "", body.as_bytes()).await;
    assert_eq!(status, 200, "{vp_json}");
    assert!(vp_json.contains("\"volumeProperties\""), "{vp_json}");
    let (status, back) = post(addr, "/api/tf/import?name=mine.vp.json", "", vp_json.as_bytes()).await;
    assert_eq!(status, 200, "{back}");
    assert_eq!(serde_json::from_str::<Value>(&back).unwrap(), tf);
    // brickcast's own JSON, both ways.
    let (status, own) = post(addr, "/api/tf/export?format=json", "", body.as_bytes()).await;
    assert_eq!(status, 200, "{own}");
    let (status, again) = post(addr, "/api/tf/import?name=mine.json", "", own.as_bytes()).await;
    assert_eq!((status, serde_json::from_str::<Value>(&again).unwrap()), (200, tf));
    // An MRML file of several: its names, then one picked.
    let vp_xml = |name: &str| {
        format!(
            r#"<VolumeProperty name="{name}" interpolation="1" shade="0" ambient="0.1" diffuse="0.9" specular="0.2" specularPower="10"
               scalarOpacity="4 0 0 100 1" gradientOpacity="4 0 1 255 1" colorTransfer="8 0 0 0 0 100 1 1 1"/>"#
        )
    };
    let mrml = format!("<MRML>{}{}</MRML>", vp_xml("First"), vp_xml("Second"));
    let (status, names) = post(addr, "/api/tf/names", "", mrml.as_bytes()).await;
    assert_eq!(
        (status, serde_json::from_str::<Value>(&names).unwrap()),
        (200, json!(["First", "Second"]))
    );
    let (status, why) = post(addr, "/api/tf/import?name=presets.xml", "", mrml.as_bytes()).await;
    assert_eq!(status, 400);
    assert!(why.contains("presets.xml") && why.contains("2 volume properties"), "{why}");
    let (status, picked) = post(addr, "/api/tf/import?name=presets.xml&pick=second", "", mrml.as_bytes()).await;
    assert_eq!(status, 200, "{picked}");
    assert_eq!(serde_json::from_str::<Value>(&picked).unwrap()["shading"], false);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_tf_files_get_a_clear_400_and_big_ones_413() {
    let addr = start(20.0).await;
    let lying = VP.replace("4 0 0 100 1", "6 0 0 100 1");
    let (status, why) = post(addr, "/api/tf/import?name=lying.vp", "", lying.as_bytes()).await;
    assert_eq!(status, 400);
    assert!(why.contains("lying.vp") && why.contains("count says 6"), "{why}");
    assert_eq!(why.matches("lying.vp").count(), 1, "{why}");
    assert_eq!(why.lines().count(), 1, "{why}");
    for (path, body, want) in [
        ("/api/tf/import?name=x.json", "{\"colors\": [", "x.json"),
        ("/api/tf/import?name=x.vp&pick=CT-AAA", VP, "picks a volume property"),
        ("/api/tf/names", "<MRML/>", "no <VolumeProperty>"),
        (
            "/api/tf/export?format=png",
            r#"{"colors":[[0,1,1,1]],"opacities":[[0,1]]}"#,
            "format 'png'",
        ),
        ("/api/tf/export", r#"{"colors":[[0,1,1,1]],"opacities":[[5,1],[1,1]]}"#, "sorted"),
    ] {
        let (status, why) = post(addr, path, "", body.as_bytes()).await;
        assert_eq!(status, 400, "{path}: {why}");
        assert!(why.contains(want), "{path}: {why}");
    }
    let big = vec![b' '; brickcast_server::tf_files::MAX_TF_FILE_BYTES + 1];
    assert_eq!(post(addr, "/api/tf/import?name=big.json", "", &big).await.0, 413);
    // Another site's page may not post to it.
    let (status, _) = post(
        addr,
        "/api/tf/import?name=mine.vp",
        "Origin: http://evil.example\r\n",
        VP.as_bytes(),
    )
    .await;
    assert_eq!(status, 403);
    // Only POST.
    assert_eq!(get(addr, "/api/tf/import", &addr.to_string()).await.0, 405);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn tf_files_need_the_token_when_the_viewer_does() {
    let token = "0123456789abcdef-token";
    let (addr, _) = start_with(ViewerConfig::default(), Access::Token(Token::new(token).unwrap())).await;
    for path in ["/api/tf/import?name=mine.vp", "/api/tf/names", "/api/tf/export"] {
        let (status, body) = post(addr, path, "", VP.as_bytes()).await;
        assert_eq!(status, 403, "{path}");
        assert!(body.contains("token"), "{body}");
    }
    let cookie = format!("Cookie: brickcast-token-{}={token}\r\n", addr.port());
    assert_eq!(post(addr, "/api/tf/import?name=mine.vp", &cookie, VP.as_bytes()).await.0, 200);
    let wrong = cookie.replace(token, "0123456789abcdef-tokem");
    assert_eq!(post(addr, "/api/tf/import?name=mine.vp", &wrong, VP.as_bytes()).await.0, 403);
}

/// A viewer of a 32³ phantom with labels 1 "left" (x < 10) and 3 "right"
/// (x ≥ 10) in the box 8 ≤ y, z < 24, shown alone.
/// Also gives the voxel volume (mL) and the world y (mm) of voxel y 7.5,
/// where the box's front face is.
async fn start_labelled() -> (SocketAddr, f64, f64) {
    use brickcast_core::labels::{Label, LabelMap, LabelMode, LabelTable};
    let volume = phantom([32, 32, 32]).unwrap();
    let mut layer = vec![0u16; 32 * 32 * 32];
    for k in 8..24 {
        for j in 8..24 {
            for i in 0..32 {
                layer[i + 32 * (j + 32 * k)] = if i < 10 { 1 } else { 3 };
            }
        }
    }
    let map = LabelMap::new([32; 3], vec![layer], *volume.geometry()).unwrap();
    let mut table = LabelTable::default();
    for (v, name, color) in [(1, "left", [1.0, 0.0, 0.0]), (3, "right", [0.0, 0.0, 1.0])] {
        let label = Label {
            name: name.into(),
            color,
            opacity: 1.0,
            visible: true,
        };
        table.insert(v, label).unwrap();
    }
    let voxel_ml = map.voxel_ml();
    let g = volume.geometry();
    let face_y = g.origin[1] + 7.5 * g.spacing[1];
    let labels = brickcast_server::Labels {
        map,
        table,
        mode: LabelMode::Alone,
        name: "test.seg.nrrd".into(),
        format: "seg.nrrd".into(),
    };
    let source = Source {
        name: "phantom".into(),
        modality: Some("CT".into()),
        description: None,
        warnings: vec![],
    };
    let viewer = Viewer::with_labels(volume, labels, source, ViewerConfig::default()).unwrap();
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    tokio::spawn(viewer.run(listener, std::future::pending()));
    (addr, voxel_ml, face_y)
}

/// The next pick reply, skipping frames.
async fn pick_reply(ws: &mut Ws) -> Value {
    loop {
        match next(ws).await {
            Reply::Image(..) => continue,
            Reply::Error(v) if v["type"] == "pick" => return v,
            other => panic!("expected a pick reply, got {other:?}"),
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn info_lists_the_labels_with_their_voxels_and_volume() {
    let (addr, voxel_ml, _) = start_labelled().await;
    let (status, info) = get(addr, "/api/info", &addr.to_string()).await;
    assert_eq!(status, 200);
    let info: Value = serde_json::from_str(&info).unwrap();
    let l = &info["labels"];
    assert_eq!(
        (&l["name"], &l["mode"], &l["layers"]),
        (&json!("test.seg.nrrd"), &json!("alone"), &json!(1))
    );
    let rows = l["labels"].as_array().unwrap();
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[0]["value"], 1);
    assert_eq!(rows[0]["name"], "left");
    assert_eq!(rows[0]["color"], json!([1.0, 0.0, 0.0]));
    assert_eq!((rows[0]["opacity"].as_f64(), rows[0]["visible"].as_bool()), (Some(1.0), Some(true)));
    assert_eq!(rows[0]["voxels"], 10 * 16 * 16);
    assert_eq!(rows[1]["voxels"], 22 * 16 * 16);
    let ml = rows[1]["ml"].as_f64().unwrap();
    assert!((ml - 22.0 * 256.0 * voxel_ml).abs() < 1e-9, "{ml}");
    // A viewer without labels says so.
    let plain = start(20.0).await;
    let (_, info) = get(plain, "/api/info", &plain.to_string()).await;
    assert_eq!(serde_json::from_str::<Value>(&info).unwrap()["labels"], Value::Null);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn label_edits_change_the_frame_and_a_pick_names_the_label_under_a_pixel() {
    let (addr, _, face_y) = start_labelled().await;
    let mut ws = connect(addr).await;
    send(&mut ws, json!({"type": "update", "seq": 1, "size": [64, 64]})).await;
    let (h, all) = full_image(&mut ws).await;
    assert_eq!((h["seq"].as_u64(), h["width"].as_u64()), (Some(1), Some(64)));
    // The centre's ray runs along y through the middle (voxel x 15.5): into "right".
    send(&mut ws, json!({"type": "pick", "seq": 2, "x": 32, "y": 32})).await;
    let p = pick_reply(&mut ws).await;
    assert_eq!((p["seq"].as_u64(), p["x"].as_u64(), p["y"].as_u64()), (Some(2), Some(32), Some(32)));
    assert_eq!(
        (&p["label"]["value"], &p["label"]["name"], &p["label"]["layer"]),
        (&json!(3), &json!("right"), &json!(0))
    );
    let world_y = p["label"]["world"][1].as_f64().unwrap();
    // Within a sample (half a voxel, 4 mm) past the face.
    assert!(
        world_y >= face_y - 1e-6 && world_y <= face_y + 4.0 + 1e-6,
        "enters the box at y = {face_y}: {p}"
    );
    // The corner's ray misses the labels.
    send(&mut ws, json!({"type": "pick", "seq": 3, "x": 0, "y": 0})).await;
    assert_eq!(pick_reply(&mut ws).await["label"], Value::Null);
    // Hiding "right" changes the frame; the centre then shows nothing.
    send(
        &mut ws,
        json!({"type": "update", "seq": 4, "labels": {"edits": [{"value": 3, "visible": false}]}}),
    )
    .await;
    let (h, hidden) = full_image(&mut ws).await;
    assert_eq!(h["seq"], 4);
    assert_ne!(all, hidden);
    send(&mut ws, json!({"type": "pick", "seq": 5, "x": 32, "y": 32})).await;
    let p = pick_reply(&mut ws).await;
    assert!(p["label"].is_null(), "{p}");
    // Solo "right" shows it again (only it); solo 0 goes back to the table.
    send(&mut ws, json!({"type": "update", "seq": 6, "labels": {"solo": 3}})).await;
    let (_, solo) = full_image(&mut ws).await;
    assert_ne!(solo, hidden);
    send(&mut ws, json!({"type": "pick", "seq": 7, "x": 32, "y": 32})).await;
    assert_eq!(pick_reply(&mut ws).await["label"]["value"], 3);
    // Bad edits and picks: clear errors, the tab stays.
    send(
        &mut ws,
        json!({"type": "update", "seq": 8, "labels": {"edits": [{"value": 2, "visible": false}]}}),
    )
    .await;
    assert!(error(&mut ws).await.contains("label 2 is not in the label map"));
    send(
        &mut ws,
        json!({"type": "update", "seq": 9, "labels": {"edits": [{"value": 1, "opacity": 3}]}}),
    )
    .await;
    assert!(error(&mut ws).await.contains("opacity 3 is not in [0, 1]"));
    send(&mut ws, json!({"type": "pick", "seq": 10, "x": 64, "y": 0})).await;
    assert!(error(&mut ws).await.contains("outside the tab's 64x64 frame"));
    // MIP draws no labels: nothing is under any pixel.
    send(&mut ws, json!({"type": "update", "seq": 11, "render": {"blend": "mip"}})).await;
    send(&mut ws, json!({"type": "pick", "seq": 12, "x": 32, "y": 32})).await;
    assert_eq!(pick_reply(&mut ws).await["label"], Value::Null);
    // A still of the label frame is a PNG of the asked size.
    send(&mut ws, json!({"type": "update", "seq": 13, "render": {"blend": "composite"}})).await;
    send(&mut ws, json!({"type": "still", "seq": 14, "size": [300, 200]})).await;
    loop {
        let (h, png) = image(&mut ws).await;
        if h["type"] == "still" {
            assert_eq!((h["width"].as_u64(), h["height"].as_u64()), (Some(300), Some(200)));
            assert_eq!(&png[1..4], b"PNG");
            break;
        }
    }
    // Without labels, a pick or a label edit is refused.
    let plain = start(20.0).await;
    let mut ws = connect(plain).await;
    send(&mut ws, json!({"type": "pick", "seq": 1, "x": 1, "y": 1})).await;
    assert!(error(&mut ws).await.contains("no label map"));
    send(&mut ws, json!({"type": "update", "seq": 2, "labels": {"mode": "fused"}})).await;
    assert!(error(&mut ws).await.contains("no label map"));
}
