//! `nimbus serve` over HTTP: editing a shader re-renders only its volume
//! and the image changes; a broken edit gives a located error and the last
//! good image stays; an include or the scene file counts as well;
//! parameters are validated; foreign hosts, path traversal and bad bodies
//! are refused. Every wait polls `/api/status` (no fixed sleeps).

use super::serve_util::*;
use serde_json::{Value, json};

fn rev(s: &Value) -> u64 {
    s["revision"].as_u64().unwrap()
}

#[test]
fn serve_edits_rerender_and_broken_edits_keep_the_last_image() {
    let (dir, scene, shader, header) = fog_bank_copy("edit");
    let srv = Server::start(&scene);
    let s0 = srv.settled(0);
    assert!(s0["error"].is_null(), "{s0}");
    assert_eq!(s0["rebuilt"], "scene");
    let g0 = s0["generation"].as_u64().unwrap();
    assert!(g0 >= 2, "preview and final passes each give images: {s0}");
    assert_eq!(s0["stage"], "final");
    assert_eq!(s0["spp"], 8);
    assert!(s0["rel_error"].as_f64().unwrap() > 0.0);
    let img0 = srv.image();

    // A shader edit that changes the image: only that volume rebuilds.
    edit(&shader, DENSITY_LINE, "    density = 4.0 * max(base_density, 0.0) * mask * breakup;");
    let s1 = srv.settled(rev(&s0));
    assert!(s1["error"].is_null(), "{s1}");
    assert!(s1["generation"].as_u64().unwrap() > g0);
    assert_eq!(s1["rebuilt"], "volume 1");
    let img1 = srv.image();
    assert_ne!(img0, img1, "the image did not change");

    // A broken edit: a located error, and the image stays.
    edit(&shader, "* mask * breakup;", "* mask * ;");
    let s2 = srv.settled(rev(&s1));
    let err = s2["error"].as_str().unwrap_or_else(|| panic!("no error: {s2}"));
    let line =
        std::fs::read_to_string(&shader).unwrap().lines().position(|l| l.contains("* mask * ;")).unwrap() + 1;
    assert!(err.contains(&format!("fog_box.osl:{line}:")), "not located at line {line}: {err}");
    assert!(err.contains("* mask * ;"), "no source line: {err}");
    assert_eq!(s2["generation"], s1["generation"], "a broken edit made an image");
    assert_eq!(srv.image(), img1, "the last good image did not stay");

    // Fixed again: the error clears.
    edit(&shader, "* mask * ;", "* mask * breakup;");
    let s3 = srv.settled(rev(&s2));
    assert!(s3["error"].is_null(), "{s3}");
    assert!(s3["generation"].as_u64().unwrap() > s1["generation"].as_u64().unwrap());

    // An include is watched too.
    save(&header, "// included by fog_box.osl\n#define UNUSED_BY_THE_SHADER 1\n");
    let s4 = srv.settled(rev(&s3));
    assert!(s4["error"].is_null(), "{s4}");
    assert_eq!(s4["rebuilt"], "volume 1");
    assert!(s4["generation"].as_u64().unwrap() > s3["generation"].as_u64().unwrap());

    // The scene file: everything rebuilds.
    edit(&scene, "fov = 55", "fov = 40");
    let s5 = srv.settled(rev(&s4));
    assert!(s5["error"].is_null(), "{s5}");
    assert_eq!(s5["rebuilt"], "scene");
    assert_ne!(srv.image(), img1);

    // A broken scene file names its line.
    edit(&scene, "fov = 40", "fov = \"wide\"");
    let s6 = srv.settled(rev(&s5));
    let err = s6["error"].as_str().unwrap_or_else(|| panic!("no error: {s6}"));
    assert!(err.contains("fog_bank.toml:") && err.contains("fov"), "{err}");
    drop(srv);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn serve_parameters_from_metadata_are_validated_and_rerender() {
    let (dir, scene, _, _) = fog_bank_copy("params");
    let srv = Server::start(&scene);
    let s0 = srv.settled(0);
    let img0 = srv.image();
    let r = srv.get("/api/params");
    assert_eq!(r.code, 200);
    let list: Value = serde_json::from_slice(&r.body).unwrap();
    let list = list.as_array().unwrap();
    let find = |id: &str| list.iter().find(|c| c["id"] == id).unwrap_or_else(|| panic!("no control {id}"));
    let amount = find("0:bank.noise_amount");
    assert_eq!(amount["type"], "float");
    assert_eq!(amount["min"], 0.0);
    assert_eq!(amount["max"], 1.0);
    assert_eq!(amount["value"].as_f64().unwrap(), 0.8, "the group file's value");
    assert!(amount["help"].as_str().unwrap().contains("breakup noise"));
    assert_eq!(find("0:bank.noise_octaves")["type"], "int");
    assert_eq!(find("0:root.scattering_color")["type"], "color");
    // Connected inputs have no control.
    assert!(!list.iter().any(|c| c["id"] == "0:root.density"));

    for (body, code) in [
        (json!({"0:bank.noise_amount": 1.5}).to_string(), 400),
        (json!({"0:bank.noise_amount": "half"}).to_string(), 400),
        (json!({"0:bank.noise_octaves": 2.5}).to_string(), 400),
        (json!({"0:root.scattering_color": [1, 2]}).to_string(), 400),
        (json!({"0:no.such": 1}).to_string(), 400),
        (json!([1, 2, 3]).to_string(), 400),
        ("{\"0:bank.noise_amount\": ".to_string(), 400),
        ("\u{0}\u{1}garbage\u{ff}".to_string(), 400),
        (String::new(), 400),
        (format!("{{\"0:bank.noise_amount\": 0.5, \"pad\": \"{}\"}}", "x".repeat(70 * 1024)), 413),
    ] {
        let r = srv.post("/api/params", body.as_bytes());
        assert_eq!(r.code, code, "{} -> {}", &body[..body.len().min(60)], r.text());
        let e: Value = serde_json::from_slice(&r.body).unwrap();
        assert!(e["error"].is_string());
    }
    // Nothing was taken: no new revision.
    assert_eq!(rev(&srv.status()), rev(&s0));

    let r = srv.post(
        "/api/params",
        json!({"0:bank.noise_amount": 0.0, "0:bank.noise_octaves": 2}).to_string().as_bytes(),
    );
    assert_eq!(r.code, 200, "{}", r.text());
    let s1 = srv.settled(rev(&s0));
    assert!(s1["error"].is_null(), "{s1}");
    assert_eq!(s1["rebuilt"], "volume 1");
    assert_ne!(srv.image(), img0, "the parameter did not change the image");
    let list: Value = serde_json::from_slice(&srv.get("/api/params").body).unwrap();
    let amount = list.as_array().unwrap().iter().find(|c| c["id"] == "0:bank.noise_amount").unwrap().clone();
    assert_eq!(amount["value"].as_f64().unwrap(), 0.0);
    drop(srv);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn serve_refuses_foreign_hosts_origins_and_paths() {
    let (dir, scene, _, _) = fog_bank_copy("security");
    let srv = Server::start(&scene);
    srv.settled(0);
    let a = srv.addr.as_str();
    let port = a.rsplit_once(':').unwrap().1;
    let local = format!("localhost:{port}");
    // DNS rebinding: a name that resolves here but is not this server.
    for host in ["evil.example", &format!("evil.example:{port}"), "127.0.0.1", "127.0.0.1:1"] {
        let r = request(a, "GET", "/api/status", &[("Host", host)], b"");
        assert_eq!(r.code, 403, "Host {host}: {}", r.text());
        let r = request(a, "GET", "/", &[("Host", host)], b"");
        assert_eq!(r.code, 403);
    }
    let r = request(a, "GET", "/api/status", &[], b"");
    assert!(matches!(r.code, 400 | 403), "no Host: {}", r.code);
    let r = request(a, "GET", "/api/status", &[("Host", &local)], b"");
    assert_eq!(r.code, 200, "localhost is this server");
    for origin in ["http://evil.example", "null", &format!("https://{a}")] {
        let r = request(a, "POST", "/api/params", &[("Host", a), ("Origin", origin)], b"{}");
        assert_eq!(r.code, 403, "Origin {origin}");
    }
    let origin = format!("http://{a}");
    let r = request(a, "POST", "/api/params", &[("Host", a), ("Origin", &origin)], b"{}");
    assert_eq!(r.code, 200, "own origin: {}", r.text());

    // No path reaches the file system.
    let secret = std::fs::read_to_string(&scene).unwrap();
    for path in [
        "/../fog_bank.toml",
        "/fog_bank.toml",
        "/%2e%2e/%2e%2e/%2e%2e/etc/passwd",
        "/../../../../etc/passwd",
        "//etc/passwd",
        "/api/../../fog_bank.toml",
        "/style.css/../fog_bank.toml",
        "/api/image.png/../../fog_bank.toml",
        "/..%2ffog_bank.toml",
        "/app.js%00.toml",
    ] {
        let r = request(a, "GET", path, &[("Host", a)], b"");
        assert!(matches!(r.code, 400 | 404), "{path}: {}", r.code);
        assert!(!r.text().contains("[camera]") && !r.text().contains("root:"), "{path} leaked a file");
        assert!(!secret.is_empty());
    }
    for (m, p, code) in [
        ("GET", "/", 200),
        ("GET", "/app.js", 200),
        ("GET", "/style.css", 200),
        ("POST", "/api/status", 405),
        ("DELETE", "/", 405),
    ] {
        assert_eq!(request(a, m, p, &[("Host", a)], b"").code, code, "{m} {p}");
    }
    // Still serving after all that.
    assert_eq!(srv.get("/api/status").code, 200);
    drop(srv);
    let _ = std::fs::remove_dir_all(dir);
}

#[test]
fn serve_event_stream_pushes_status() {
    use std::io::{BufRead, BufReader, Write};
    let (dir, scene, shader, _) = fog_bank_copy("events");
    let srv = Server::start(&scene);
    let s0 = srv.settled(0);
    let mut s = std::net::TcpStream::connect(&srv.addr).unwrap();
    s.set_read_timeout(Some(TIMEOUT)).unwrap();
    write!(s, "GET /api/events HTTP/1.1\r\nHost: {}\r\n\r\n", srv.addr).unwrap();
    let mut r = BufReader::new(s);
    let mut line = String::new();
    r.read_line(&mut line).unwrap();
    assert!(line.starts_with("HTTP/1.1 200"), "{line}");
    edit(&shader, DENSITY_LINE, "    density = 2.0 * max(base_density, 0.0) * mask * breakup;");
    // Events arrive until one reports an image of the edit.
    let want = rev(&s0);
    loop {
        line.clear();
        assert!(r.read_line(&mut line).unwrap() > 0, "the stream closed");
        if let Some(d) = line.strip_prefix("data: ") {
            let v: Value = serde_json::from_str(d).unwrap();
            if v["image_revision"].as_u64().unwrap() > want {
                break;
            }
        }
    }
    drop(srv);
    let _ = std::fs::remove_dir_all(dir);
}
