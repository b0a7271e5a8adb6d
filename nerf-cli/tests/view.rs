//! `nerf view`: its routes answered by the library on a tiny trained run, and the page in a real
//! headless browser (Debian's `chromium`, or `$NERF_BROWSER`): the page loads and renders, a
//! drag across the view (pointer events through the page's own handlers) changes the image,
//! and the depth toggle changes it again. Without a browser the test says it skipped (on stderr,
//! which cargo shows); with `NERF_REQUIRE_BROWSER=1` (as CI sets) that is a failure.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Command, Output, Stdio};

mod common;
use common::{builtin_train, nerf, stderr};

fn ok(o: Output) -> Output {
    assert!(o.status.success(), "failed: {}", stderr(&o));
    o
}

fn trained(d: &Path) {
    ok(nerf(d, &builtin_train("--preset fast", "40", 1, "run")));
}

#[test]
fn the_routes_answer_the_page_renders_files_and_refusals() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    trained(d);
    let run = session::data::load_run(&d.join("run")).unwrap();
    let data = scene::procedural_scene(&scene::ProceduralOptions::default())
        .unwrap()
        .dataset;
    let v = session::view::Viewer::new(&run, &data.train, data.near, data.far).unwrap();
    let page = v.respond("/");
    assert_eq!(
        (page.status, page.content_type),
        (200, "text/html; charset=utf-8")
    );
    assert!(String::from_utf8(page.body)
        .unwrap()
        .contains("drag to orbit"));
    let info: serde_json::Value = serde_json::from_slice(&v.respond("/info").body).unwrap();
    assert_eq!(
        (info["width"].as_u64(), info["step"].as_u64()),
        (Some(64), Some(40))
    );
    let r = info["radius"].as_f64().unwrap();
    assert!(
        (r - 4.0).abs() < 0.05,
        "the built-in cameras are 4 from the origin: {r}"
    );
    let png = |q: &str| {
        let a = v.respond(&format!("/render?{q}"));
        assert_eq!(
            (a.status, a.content_type),
            (200, "image/png"),
            "{}",
            String::from_utf8_lossy(&a.body)
        );
        assert!(a.render_seconds.is_some());
        image::load_from_memory(&a.body).unwrap().to_rgb8()
    };
    let a = png("az=0&el=30&r=4&w=48");
    assert_eq!(a.dimensions(), (48, 48));
    let b = png("az=90&el=30&r=4&w=48");
    let depth = png("az=0&el=30&r=4&w=48&depth=1");
    assert_ne!(a.as_raw(), b.as_raw(), "another azimuth, another picture");
    assert_ne!(a.as_raw(), depth.as_raw(), "depth is not colour");
    // The scene fills the middle: its centre pixel is not the black background.
    assert!(
        a.get_pixel(24, 24).0.iter().any(|&c| c > 30),
        "{:?}",
        a.get_pixel(24, 24)
    );
    let f = v.respond("/file/metrics.csv");
    assert_eq!(f.status, 200);
    assert!(String::from_utf8(f.body).unwrap().starts_with("step,"));
    for (url, status, needle) in [
        ("/render?az=0&el=95&r=4&w=48", 400, "[-89, 89]"),
        ("/render?az=0&el=0&r=4", 400, "`w` is missing"),
        ("/file/checkpoint.safetensors", 404, "no such page"),
        ("/file/../config.json", 404, "no such page"),
        ("/nothing", 404, "no such page"),
    ] {
        let a = v.respond(url);
        let text = String::from_utf8(a.body).unwrap();
        assert!(
            a.status == status && text.contains(needle),
            "{url}: {} {text}",
            a.status
        );
    }
}

/// GET `path` from the local HTTP server on `port`: the body, or None where it does not answer.
/// The browser keeps the connection open, so the body is read to its Content-Length.
fn http_get(port: u16, path: &str) -> Option<String> {
    let mut s = std::net::TcpStream::connect(("127.0.0.1", port)).ok()?;
    s.set_read_timeout(Some(std::time::Duration::from_secs(10)))
        .ok()?;
    write!(s, "GET {path} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n").ok()?;
    let mut r = BufReader::new(s);
    let mut len = None;
    loop {
        let mut header = String::new();
        r.read_line(&mut header).ok()?;
        let header = header.trim_end();
        if header.is_empty() {
            break;
        }
        if let Some((k, v)) = header.split_once(':') {
            if k.eq_ignore_ascii_case("content-length") {
                len = v.trim().parse::<usize>().ok();
            }
        }
    }
    let mut body = vec![0; len?];
    std::io::Read::read_exact(&mut r, &mut body).ok()?;
    String::from_utf8(body).ok()
}

/// The text of an HTML-escaped string (as the browser lists page titles).
fn unescape(s: &str) -> String {
    s.replace("&quot;", "\"")
        .replace("&#39;", "'")
        .replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&amp;", "&")
}

/// Opens `url?selftest` in a headless `browser` and waits, in real time, for the page to put its
/// report in its title (read through the browser's DevTools HTTP list of pages). Real time, not
/// `--virtual-time-budget`: virtual time jumps ahead while the page waits on an image decode,
/// and a loaded machine then dumped the page before its full frame had arrived.
fn selftest_in(browser: &str, url: &str, d: &Path) -> Result<String, String> {
    use std::os::unix::process::CommandExt;
    let profile = d.join("browser-profile");
    let mut child = Command::new(browser)
        .args(["--headless", "--no-sandbox", "--disable-gpu"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("--remote-debugging-port=0")
        .arg(format!("{url}?selftest"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .map_err(|e| format!("{browser} did not start: {e}"))?;
    let started = std::time::Instant::now();
    let mut last = String::from("(no page listed yet)");
    let report = loop {
        let port = std::fs::read_to_string(profile.join("DevToolsActivePort"))
            .ok()
            .and_then(|t| t.lines().next()?.trim().parse::<u16>().ok());
        let pages = port.and_then(|p| http_get(p, "/json/list"));
        let titles: Vec<String> = pages
            .and_then(|b| serde_json::from_str::<serde_json::Value>(&b).ok())
            .and_then(|v| v.as_array().cloned())
            .unwrap_or_default()
            .iter()
            .filter(|p| p["type"] == "page")
            .filter_map(|p| p["title"].as_str().map(String::from))
            .collect();
        if let Some(t) = titles.iter().find_map(|t| t.strip_prefix("SELFTEST ")) {
            break Ok(unescape(t));
        }
        if let Some(t) = titles.first() {
            last = t.clone();
        }
        if let Ok(Some(status)) = child.try_wait() {
            break Err(format!(
                "{browser} exited ({status}) before the page reported; its title: {last}"
            ));
        }
        if started.elapsed() > std::time::Duration::from_secs(600) {
            break Err(format!(
                "no self-test report after 600 s; the page's title: {last}"
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(250));
    };
    // The whole group: the browser and the processes it started.
    unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
    let _ = child.wait();
    report
}

/// The first browser found: `$NERF_BROWSER`, else chromium by its usual names.
fn browser() -> Option<String> {
    let candidates = std::env::var("NERF_BROWSER").into_iter().chain(
        [
            "chromium",
            "chromium-browser",
            "google-chrome",
            "google-chrome-stable",
        ]
        .map(String::from),
    );
    candidates.into_iter().find(|b| {
        Command::new(b)
            .arg("--version")
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    })
}

#[test]
fn in_a_headless_browser_the_page_renders_and_a_drag_and_the_depth_toggle_change_it() {
    let Some(browser) = browser() else {
        if std::env::var_os("NERF_REQUIRE_BROWSER").is_some_and(|v| v == "1") {
            panic!("no browser could be started (chromium, or $NERF_BROWSER) and NERF_REQUIRE_BROWSER=1");
        }
        // Written to the stream itself, not through the captured eprintln!, so it shows.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the headless-browser test of nerf view: no chromium found (set NERF_BROWSER)"
        );
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    trained(d);
    let mut server = Command::new(env!("CARGO_BIN_EXE_nerf"))
        .current_dir(d)
        .args(["view", "run", "--port", "0"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(server.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let url = line
        .split_whitespace()
        .find(|w| w.starts_with("http://"))
        .map(String::from);
    let report = url.as_ref().map(|url| selftest_in(&browser, url, d));
    // Stop the server as Ctrl-C would: it exits cleanly.
    unsafe { libc::kill(server.id() as i32, libc::SIGTERM) };
    let status = server.wait().unwrap();
    let url = url.unwrap_or_else(|| panic!("nerf view printed no address: {line}"));
    let report = report
        .unwrap()
        .unwrap_or_else(|e| panic!("{url}?selftest: {e}"));
    let r: serde_json::Value = serde_json::from_str(&report).unwrap();
    eprintln!("{browser}: {r}");
    assert_eq!(r["loaded"], true, "{r}");
    assert_eq!(r["drag_changed"], true, "{r}");
    assert_eq!(r["depth_changed"], true, "{r}");
    assert_eq!(r["size"][0], 256, "full frames are at least 256 wide: {r}");
    assert!(
        r["azimuth"].as_f64().unwrap() < 0.0,
        "the drag turned the camera: {r}"
    );
    assert!(status.success(), "nerf view exits 0 on SIGTERM: {status:?}");
}
