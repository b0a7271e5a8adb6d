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
    let result = url.as_ref().map(|url| {
        Command::new(&browser)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--virtual-time-budget=60000",
                "--dump-dom",
            ])
            .arg(format!("{url}?selftest"))
            .output()
            .unwrap()
    });
    // Stop the server as Ctrl-C would: it exits cleanly.
    unsafe { libc::kill(server.id() as i32, libc::SIGTERM) };
    let status = server.wait().unwrap();
    let url = url.unwrap_or_else(|| panic!("nerf view printed no address: {line}"));
    let dom = String::from_utf8_lossy(&result.unwrap().stdout).into_owned();
    let report = dom
        .lines()
        .find_map(|l| l.split("SELFTEST ").nth(1))
        .map(|s| {
            s.split("</pre>")
                .next()
                .unwrap_or(s)
                .replace("&quot;", "\"")
        })
        .unwrap_or_else(|| panic!("no self-test result in the page at {url}:\n{dom}"));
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
