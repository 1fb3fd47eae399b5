//! The HTTP side: routing by exact path, the Host/Origin checks, body
//! limits and the event stream.
//!
//! Routes (anything else is a 404; the query string is ignored):
//! `GET /`, `/app.js`, `/style.css` (compiled-in assets), `GET
//! /api/status`, `GET /api/image.png`, `GET /api/params` (the controls),
//! `POST /api/params` (`{"ID": value, ...}`), `GET /api/events`
//! (server-sent events: one `status` event per change of state).
//!
//! A thread per request, at most [`MAX_CONNECTIONS`] at once (an event
//! stream holds its thread until the page closes it).

use std::io::{Read, Write};
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use serde_json::{Value, json};
use tiny_http::{Header, Method, Request, Response};

use super::params;
use super::session::Change;
use super::state::Shared;

/// Largest request body accepted.
pub const MAX_BODY: usize = 64 * 1024;
/// Requests handled at once; more get a 503.
pub const MAX_CONNECTIONS: usize = 64;

const INDEX_HTML: &str = include_str!("page/index.html");
const APP_JS: &str = include_str!("page/app.js");
const STYLE_CSS: &str = include_str!("page/style.css");

/// Serves until the shared shutdown flag is set.
pub fn serve(server: &tiny_http::Server, shared: &Arc<Shared>, addr: SocketAddr) {
    let active = Arc::new(AtomicUsize::new(0));
    let allowed = Arc::new(allowed_hosts(addr));
    loop {
        if shared.shutdown.load(Ordering::SeqCst) {
            return;
        }
        let req = match server.recv_timeout(Duration::from_millis(200)) {
            Ok(Some(r)) => r,
            Ok(None) => continue,
            Err(_) => return,
        };
        if active.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
            active.fetch_sub(1, Ordering::SeqCst);
            let _ = req.respond(text(503, "too many connections"));
            continue;
        }
        let (sh, al) = (shared.clone(), allowed.clone());
        let slot = Slot(active.clone());
        std::thread::spawn(move || {
            let _slot = slot;
            handle(req, &sh, &al);
        });
    }
}

/// A connection's place in [`MAX_CONNECTIONS`], given back on drop (also
/// if its thread panics).
struct Slot(Arc<AtomicUsize>);

impl Drop for Slot {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::SeqCst);
    }
}

/// The `Host` values that name this server: its address and, on the
/// loopback, `localhost`.
pub fn allowed_hosts(addr: SocketAddr) -> Vec<String> {
    let port = addr.port();
    let mut v = vec![addr.to_string()];
    if addr.ip().is_loopback() {
        v.push(format!("localhost:{port}"));
        v.push(format!("127.0.0.1:{port}"));
        v.push(format!("[::1]:{port}"));
    }
    v
}

fn header<'a>(req: &'a Request, name: &'static str) -> Option<&'a str> {
    req.headers().iter().find(|h| h.field.equiv(name)).map(|h| h.value.as_str())
}

/// Why a request is refused, if it is: its `Host` must be one of
/// `allowed`, and its `Origin`, if any, `http://` one of them.
pub fn refuse(host: Option<&str>, origin: Option<&str>, allowed: &[String]) -> Option<&'static str> {
    let ok = |h: &str| allowed.iter().any(|a| a.eq_ignore_ascii_case(h));
    match host {
        Some(h) if ok(h) => {}
        _ => return Some("forbidden: the Host header does not name this server"),
    }
    if let Some(o) = origin
        && !o.strip_prefix("http://").is_some_and(ok)
    {
        return Some("forbidden: cross-origin request");
    }
    None
}

fn text(code: u16, s: &str) -> Response<std::io::Cursor<Vec<u8>>> {
    Response::from_string(s).with_status_code(code).with_header(ct("text/plain; charset=utf-8"))
}

fn json_response(code: u16, v: &Value) -> Response<std::io::Cursor<Vec<u8>>> {
    Response::from_string(v.to_string()).with_status_code(code).with_header(ct("application/json"))
}

fn ct(v: &str) -> Header {
    Header::from_bytes("Content-Type", v).expect("a valid header")
}

fn nocache() -> Header {
    Header::from_bytes("Cache-Control", "no-store").expect("a valid header")
}

fn handle(mut req: Request, shared: &Shared, allowed: &[String]) {
    if let Some(why) = refuse(header(&req, "Host"), header(&req, "Origin"), allowed) {
        let _ = req.respond(text(403, why));
        return;
    }
    let path = req.url().split(['?', '#']).next().unwrap_or("").to_string();
    let method = req.method().clone();
    let resp = match (&method, path.as_str()) {
        (Method::Get | Method::Head, "/" | "/index.html") => {
            Response::from_string(INDEX_HTML).with_header(ct("text/html; charset=utf-8"))
        }
        (Method::Get | Method::Head, "/app.js") => {
            Response::from_string(APP_JS).with_header(ct("text/javascript; charset=utf-8"))
        }
        (Method::Get | Method::Head, "/style.css") => {
            Response::from_string(STYLE_CSS).with_header(ct("text/css; charset=utf-8"))
        }
        (Method::Get, "/api/status") => json_response(200, &shared.state().status_json()),
        (Method::Get, "/api/image.png") => {
            let (png, generation) = {
                let st = shared.state();
                (st.png.clone(), st.generation)
            };
            if png.is_empty() {
                text(503, "no image yet")
            } else {
                Response::from_data(png.as_slice().to_vec())
                    .with_header(ct("image/png"))
                    .with_header(Header::from_bytes("X-Generation", generation.to_string()).expect("valid"))
            }
        }
        (Method::Get, "/api/params") => {
            let st = shared.state();
            json_response(200, &Value::Array(st.controls.iter().map(|c| c.to_json()).collect()))
        }
        (Method::Post, "/api/params") => post_params(&mut req, shared),
        (Method::Get, "/api/events") => {
            events(req, shared);
            return;
        }
        (
            _,
            "/" | "/index.html" | "/app.js" | "/style.css" | "/api/status" | "/api/image.png" | "/api/events",
        ) => text(405, "method not allowed"),
        _ => text(404, "not found"),
    };
    let _ = req.respond(resp.with_header(nocache()));
}

/// Reads at most [`MAX_BODY`] bytes; `Err` with the response otherwise.
pub fn read_body(r: &mut dyn Read, declared: Option<usize>) -> Result<Vec<u8>, (u16, String)> {
    if declared.is_some_and(|n| n > MAX_BODY) {
        return Err((413, format!("body larger than {MAX_BODY} bytes")));
    }
    let mut body = Vec::new();
    match r.take(MAX_BODY as u64 + 1).read_to_end(&mut body) {
        Ok(_) if body.len() > MAX_BODY => Err((413, format!("body larger than {MAX_BODY} bytes"))),
        Ok(_) => Ok(body),
        Err(e) => Err((400, format!("cannot read the body: {e}"))),
    }
}

/// Validates posted values and queues the volumes they change.
pub fn apply_params(shared: &Shared, body: &[u8]) -> (u16, Value) {
    let v: Value = match serde_json::from_slice(body) {
        Ok(v) => v,
        Err(e) => return (400, json!({ "error": format!("bad JSON: {e}") })),
    };
    let vals = {
        let st = shared.state();
        params::validate(&st.controls, &v)
    };
    match vals {
        Err(e) => (400, json!({ "error": e })),
        Ok(vals) => {
            let n = vals.len();
            let c = Change { values: vals, ..Change::default() };
            if n > 0 {
                shared.submit(c);
            }
            (200, json!({ "accepted": n }))
        }
    }
}

fn post_params(req: &mut Request, shared: &Shared) -> Response<std::io::Cursor<Vec<u8>>> {
    let declared = req.body_length();
    match read_body(req.as_reader(), declared) {
        Err((code, msg)) => json_response(code, &json!({ "error": msg })),
        Ok(body) => {
            let (code, v) = apply_params(shared, &body);
            json_response(code, &v)
        }
    }
}

/// Server-sent events: a `status` event now and at every change of state,
/// a comment every 15 s to keep the connection open, until the page goes.
fn events(req: Request, shared: &Shared) {
    let mut w = req.into_writer();
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n";
    if w.write_all(head.as_bytes()).and_then(|_| w.flush()).is_err() {
        return;
    }
    let mut last = String::new();
    loop {
        let msg = {
            let mut st = shared.state();
            loop {
                if shared.shutdown.load(Ordering::SeqCst) {
                    return;
                }
                let s = st.status_json().to_string();
                if s != last {
                    break Some(s);
                }
                let (g, t) =
                    shared.wake.wait_timeout(st, Duration::from_secs(15)).unwrap_or_else(|e| e.into_inner());
                st = g;
                if t.timed_out() {
                    break None;
                }
            }
        };
        let out = match msg {
            Some(s) => {
                let o = format!("event: status\ndata: {s}\n\n");
                last = s;
                o
            }
            None => ": keep-alive\n\n".to_string(),
        };
        if w.write_all(out.as_bytes()).and_then(|_| w.flush()).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn foreign_hosts_and_origins_are_refused() {
        let a = allowed_hosts("127.0.0.1:8123".parse().unwrap());
        assert_eq!(refuse(Some("127.0.0.1:8123"), None, &a), None);
        assert_eq!(refuse(Some("localhost:8123"), Some("http://localhost:8123"), &a), None);
        for (h, o) in [
            (None, None),
            (Some("evil.example:8123"), None),
            (Some("127.0.0.1:8124"), None),
            (Some("127.0.0.1"), None),
            (Some("127.0.0.1:8123"), Some("http://evil.example")),
            (Some("127.0.0.1:8123"), Some("null")),
            (Some("127.0.0.1:8123"), Some("https://127.0.0.1:8123")),
        ] {
            assert!(refuse(h, o, &a).is_some(), "{h:?} {o:?} accepted");
        }
    }

    #[test]
    fn bodies_are_limited() {
        let big = vec![b'x'; MAX_BODY + 1];
        assert_eq!(read_body(&mut big.as_slice(), None).unwrap_err().0, 413);
        assert_eq!(read_body(&mut &b"{}"[..], Some(MAX_BODY + 1)).unwrap_err().0, 413);
        assert_eq!(read_body(&mut &b"{}"[..], Some(2)).unwrap(), b"{}");
    }
}
