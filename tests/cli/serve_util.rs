//! Helpers of the `nimbus serve` tests: a temporary copy of a library
//! example with a shader file to edit, the server as a child process, and
//! a small HTTP/1.1 client over a TCP stream (raw, so tests can send any
//! Host, Origin, path or body).

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

/// How long any wait may take before the test fails (generous: CI builds
/// on the other core).
pub const TIMEOUT: Duration = Duration::from_secs(120);

/// The line of fog_box.osl the tests edit.
pub const DENSITY_LINE: &str = "    density = max(base_density, 0.0) * mask * breakup;";

/// examples/fog_bank.toml in a fresh folder, its fog_box layer a local
/// copy of the library's shader that includes a local header. Returns
/// (folder, scene, shader, header).
pub fn fog_bank_copy(name: &str) -> (PathBuf, PathBuf, PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("nimbus-serve-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ex = repo.join("examples");
    // Small and quick: the tests look at changes, not at quality.
    let scene = std::fs::read_to_string(ex.join("fog_bank.toml"))
        .unwrap()
        .replace("resolution = [320, 180]", "resolution = [96, 54]")
        .replace("spp = 16", "spp = 8");
    std::fs::write(dir.join("fog_bank.toml"), scene).unwrap();
    let group = std::fs::read_to_string(ex.join("fog_bank.group"))
        .unwrap()
        .replace("shader fog_box bank", "shader fog_box.osl bank");
    std::fs::write(dir.join("fog_bank.group"), group).unwrap();
    let shader = std::fs::read_to_string(repo.join("shaders/lib/fog_box.osl"))
        .unwrap()
        .replace("#include \"nimbus_noise.h\"", "#include \"nimbus_noise.h\"\n#include \"local.h\"");
    assert!(shader.contains(DENSITY_LINE), "fog_box.osl changed: update the serve tests");
    std::fs::write(dir.join("fog_box.osl"), shader).unwrap();
    std::fs::write(dir.join("local.h"), "// included by fog_box.osl\n").unwrap();
    let p = |n: &str| dir.join(n);
    (p(""), p("fog_bank.toml"), p("fog_box.osl"), p("local.h"))
}

/// Replaces `from` by `to` in the file (an editor's save).
pub fn edit(path: &Path, from: &str, to: &str) {
    let t = std::fs::read_to_string(path).unwrap();
    assert!(t.contains(from), "{} has no `{from}`", path.display());
    save(path, &t.replacen(from, to, 1));
}

/// Writes the file as editors save: a temporary file renamed over it, so
/// the server never reads it half written.
pub fn save(path: &Path, text: &str) {
    let tmp = path.with_extension("saving");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

/// `nimbus serve` on a free port, killed on drop.
pub struct Server {
    pub child: Child,
    pub addr: String,
}

impl Server {
    pub fn start(scene: &Path) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_nimbus"))
            .args(["serve", scene.to_str().unwrap(), "--port", "0"])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("run nimbus serve");
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let addr = line
            .trim()
            .rsplit_once("http://")
            .map(|(_, a)| a.to_string())
            .unwrap_or_else(|| panic!("no address in `{line}`"));
        Server { child, addr }
    }

    pub fn url(&self, path: &str) -> String {
        format!("http://{}{path}", self.addr)
    }

    pub fn get(&self, path: &str) -> Response {
        request(&self.addr, "GET", path, &[("Host", &self.addr)], b"")
    }

    pub fn post(&self, path: &str, body: &[u8]) -> Response {
        request(&self.addr, "POST", path, &[("Host", &self.addr), ("Content-Type", "application/json")], body)
    }

    pub fn status(&self) -> Value {
        let r = self.get("/api/status");
        assert_eq!(r.code, 200, "{}", r.text());
        serde_json::from_slice(&r.body).unwrap()
    }

    /// Polls the status until `f` holds; panics after [`TIMEOUT`].
    pub fn wait(&self, what: &str, f: impl Fn(&Value) -> bool) -> Value {
        let t0 = Instant::now();
        loop {
            let s = self.status();
            if f(&s) {
                return s;
            }
            assert!(t0.elapsed() < TIMEOUT, "timed out waiting for {what}; status {s}");
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Waits until the server is idle with an image from a revision after
    /// `after` (or an error), and returns the status.
    pub fn settled(&self, after: u64) -> Value {
        self.wait("the server to settle", |s| {
            s["revision"].as_u64().unwrap() > after
                && !s["busy"].as_bool().unwrap()
                && (s["error"].is_string() || s["image_revision"].as_u64().unwrap() > after)
        })
    }

    pub fn image(&self) -> Vec<u8> {
        let r = self.get("/api/image.png");
        assert_eq!(r.code, 200);
        assert_eq!(r.header("content-type"), Some("image/png"));
        r.body
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub struct Response {
    pub code: u16,
    pub headers: Vec<(String, String)>,
    pub body: Vec<u8>,
}

impl Response {
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }
}

/// One request on its own connection (`Connection: close`), read to the
/// end of the connection. `headers` are sent as given (no Host is added).
pub fn request(addr: &str, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> Response {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(TIMEOUT)).unwrap();
    let mut head = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    for (k, v) in headers {
        head += &format!("{k}: {v}\r\n");
    }
    if method == "POST" {
        head += &format!("Content-Length: {}\r\n", body.len());
    }
    head += "\r\n";
    s.write_all(head.as_bytes()).unwrap();
    // The server may answer (413) before the whole body is read.
    let _ = s.write_all(body);
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    parse_response(&raw)
}

fn parse_response(raw: &[u8]) -> Response {
    let end = raw.windows(4).position(|w| w == b"\r\n\r\n").unwrap_or_else(|| {
        panic!("no response head in {:?}", String::from_utf8_lossy(raw));
    });
    let head = String::from_utf8_lossy(&raw[..end]).into_owned();
    let mut lines = head.split("\r\n");
    let code = lines.next().unwrap().split_whitespace().nth(1).unwrap().parse().unwrap();
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect();
    let mut body = raw[end + 4..].to_vec();
    let chunked = headers
        .iter()
        .any(|(k, v)| k.eq_ignore_ascii_case("transfer-encoding") && v.eq_ignore_ascii_case("chunked"));
    if chunked {
        let mut out = Vec::new();
        let mut rest = &body[..];
        while let Some(i) = rest.windows(2).position(|w| w == b"\r\n") {
            let n = usize::from_str_radix(String::from_utf8_lossy(&rest[..i]).trim(), 16).unwrap_or(0);
            if n == 0 {
                break;
            }
            out.extend_from_slice(&rest[i + 2..i + 2 + n]);
            rest = &rest[i + 2 + n + 2..];
        }
        body = out;
    }
    Response { code, headers, body }
}
