//! `nimbus serve` in a real browser: headless Chromium (Debian's
//! `chromium` and `chromium-driver`, which `scripts/setup.sh` installs)
//! driven over WebDriver by `fantoccini`. The page loads and shows an
//! image; saving the shader updates the image on the page; moving a
//! slider changes the parameter and the image; a broken edit shows the
//! located error.
//!
//! Without Chromium the test fails under CI (`CI` set) and says so
//! loudly elsewhere; it never passes silently in CI.

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use super::serve_util::*;
use fantoccini::{ClientBuilder, Locator};
use serde_json::{Value, json};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";

struct Driver(Child);

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Polls `f` (a JS expression's value) until `ok`; panics after TIMEOUT.
async fn until(c: &fantoccini::Client, what: &str, js: &str, ok: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let v = c.execute(&format!("return {js};"), vec![]).await.unwrap();
        if ok(&v) {
            return v;
        }
        assert!(t0.elapsed() < TIMEOUT, "timed out waiting for {what} (last {v})");
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

/// With `NIMBUS_SERVE_SCREENSHOTS=DIR`, a screenshot of the page as
/// `DIR/serve_NAME.png` (to look at the page; not checked).
async fn shot(c: &fantoccini::Client, name: &str) {
    if let Some(dir) = std::env::var_os("NIMBUS_SERVE_SCREENSHOTS") {
        let png = c.screenshot().await.unwrap();
        std::fs::write(Path::new(&dir).join(format!("serve_{name}.png")), png).unwrap();
    }
}

/// The image's box is inside the viewport, the status line below it and
/// in view, and the image at most 3 times (app.js's `MAX_UPSCALE`) its own
/// width.
async fn assert_fits(c: &fantoccini::Client, window: &str) {
    let js = "const r = (id) => document.getElementById(id).getBoundingClientRect();\
              const i = r('image'), s = r('status');\
              return [i.left, i.top, i.right, i.bottom, s.top, s.bottom, innerWidth, innerHeight,\
                      document.getElementById('image').naturalWidth];";
    let v = c.execute(js, vec![]).await.unwrap();
    let n: Vec<f64> = v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let [left, top, right, bottom, status_top, status_bottom, vw, vh, natural] = n[..] else { panic!("{v}") };
    assert!(
        left >= 0.0 && top >= 0.0 && right <= vw && bottom <= vh,
        "{window}: image outside the viewport: {v}"
    );
    assert!(
        status_top >= bottom - 0.5 && status_bottom <= vh,
        "{window}: the status line is out of view: {v}"
    );
    assert!(right - left <= 3.0 * natural + 0.5, "{window}: the image is scaled past 3x: {v}");
}

#[tokio::test(flavor = "current_thread")]
async fn serve_page_in_headless_chromium() {
    if !Path::new(CHROMIUM).exists() || !Path::new(CHROMEDRIVER).exists() {
        let msg = format!(
            "{CHROMIUM} or {CHROMEDRIVER} is missing: run scripts/setup.sh (it installs Debian's chromium and chromium-driver)"
        );
        if std::env::var_os("CI").is_some() {
            panic!("{msg}");
        }
        eprintln!("\n*** SKIPPED serve_page_in_headless_chromium: {msg} ***\n");
        return;
    }
    let (dir, scene, shader, _) = fog_bank_copy("browser");
    let srv = Server::start(&scene);
    let s0 = srv.settled(0);

    let port = free_port();
    let _driver = Driver(
        Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start chromedriver"),
    );
    let profile = dir.join("chromium-profile");
    let caps = json!({
        "goog:chromeOptions": {
            "binary": CHROMIUM,
            "args": [
                "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--disable-dev-shm-usage", "--window-size=1000,700",
                format!("--user-data-dir={}", profile.display()),
            ]
        }
    });
    let mut builder = ClientBuilder::new(hyper_util::client::legacy::connect::HttpConnector::new());
    builder.capabilities(caps.as_object().unwrap().clone());
    // chromedriver takes a moment to listen.
    let t0 = Instant::now();
    let c = loop {
        match builder.connect(&format!("http://127.0.0.1:{port}")).await {
            Ok(c) => break c,
            Err(e) => {
                assert!(t0.elapsed() < TIMEOUT, "cannot start a Chromium session: {e}");
                tokio::time::sleep(Duration::from_millis(100)).await;
            }
        }
    };

    // The page loads and shows the image.
    c.goto(&srv.url("/")).await.unwrap();
    let gen0 = s0["generation"].as_u64().unwrap();
    until(&c, "the first image", "Number(document.getElementById('image').dataset.generation)", |v| {
        v.as_u64().is_some_and(|g| g >= gen0)
    })
    .await;
    let w = until(&c, "the image to decode", "document.getElementById('image').naturalWidth", |v| {
        v.as_u64().is_some_and(|w| w > 0)
    })
    .await;
    assert_eq!(w, s0["width"]);
    // The image fits the window with the status line in view, and is not
    // blown up past app.js's MAX_UPSCALE; also in a window too short for
    // the image at that scale.
    assert_fits(&c, "1000x700").await;
    c.set_window_size(1000, 320).await.unwrap();
    assert_fits(&c, "1000x320").await;
    c.set_window_size(1000, 700).await.unwrap();
    let src0 = c.execute("return document.getElementById('image').src;", vec![]).await.unwrap();

    // Saving the shader updates the image on the page.
    edit(&shader, DENSITY_LINE, "    density = 4.0 * max(base_density, 0.0) * mask * breakup;");
    let s1 = srv.settled(s0["revision"].as_u64().unwrap());
    assert!(s1["error"].is_null(), "{s1}");
    let g1 = s1["generation"].as_u64().unwrap();
    until(
        &c,
        "the edited image on the page",
        "Number(document.getElementById('image').dataset.generation)",
        |v| v.as_u64().is_some_and(|g| g >= g1),
    )
    .await;
    let src1 = c.execute("return document.getElementById('image').src;", vec![]).await.unwrap();
    assert_ne!(src0, src1);

    // A slider changes a parameter.
    let slider =
        c.wait().for_element(Locator::Css("input[type=range][data-id='0:bank.noise_amount']")).await.unwrap();
    let before = slider.prop("value").await.unwrap();
    assert_eq!(before.as_deref(), Some("0.8"));
    // Keyboard input on a focused range input fires `input` events, as a
    // drag does (WebDriver focuses the element first).
    slider.send_keys(&fantoccini::key::Key::Home.to_string()).await.unwrap();
    let value = || {
        let list: Value = serde_json::from_slice(&srv.get("/api/params").body).unwrap();
        list.as_array().unwrap().iter().find(|c| c["id"] == "0:bank.noise_amount").unwrap()["value"].clone()
    };
    let s2 = srv.wait("the slider's value to render", |s| {
        s["revision"].as_u64().unwrap() > s1["revision"].as_u64().unwrap()
            && !s["busy"].as_bool().unwrap()
            && s["image_revision"] == s["revision"]
            && value().as_f64() == Some(0.0)
    });
    assert!(s2["error"].is_null(), "{s2}");
    let g2 = s2["generation"].as_u64().unwrap();
    until(&c, "the re-rendered image", "Number(document.getElementById('image').dataset.generation)", |v| {
        v.as_u64().is_some_and(|g| g >= g2)
    })
    .await;

    shot(&c, "params").await;

    // A broken edit shows the located error, and the image stays.
    edit(&shader, "* mask * breakup;", "* mask * ;");
    let s3 = srv.settled(s2["revision"].as_u64().unwrap());
    assert!(s3["error"].is_string(), "{s3}");
    let shown = until(
        &c,
        "the error on the page",
        "(function(){const e=document.getElementById('error');return e.hidden?'':e.textContent;})()",
        |v| v.as_str().is_some_and(|s| s.contains("fog_box.osl:")),
    )
    .await;
    assert!(shown.as_str().unwrap().contains("* mask * ;"), "no source line: {shown}");
    let g = c
        .execute("return Number(document.getElementById('image').dataset.generation);", vec![])
        .await
        .unwrap();
    assert_eq!(g.as_u64(), Some(g2.max(s3["generation"].as_u64().unwrap())));
    assert_eq!(s3["generation"], s2["generation"], "a broken edit made an image");

    shot(&c, "error").await;
    c.close().await.unwrap();
    drop(srv);
    let _ = std::fs::remove_dir_all(dir);
}
