//! `nerf view RUN`: a page on localhost that renders a trained run from where the user drags
//! the camera, with the run's charts, metrics and configuration beside it.
//!
//! The camera orbits the world origin with +z up (as `nerf render`'s orbits do), starting at
//! the training cameras' mean distance and elevation and at the first camera's azimuth; its
//! intrinsics are the training split's, scaled to the width asked for. The page asks for a
//! quarter-width frame first and then the full one, so a drag answers at once and sharpens
//! after. The routes ([`Viewer::respond`], testable without a socket):
//!
//! | route | answer |
//! | --- | --- |
//! | `/` | the page (one HTML file with its script, no other assets) |
//! | `/info` | JSON: the run, the starting camera, the image size, a description |
//! | `/render?az=DEG&el=DEG&r=R&w=PIXELS&depth=0\|1` | a PNG of the view (colour, or depth from near (dark) to far (light) with pixels below opacity 0.5 black); header `X-Render-Seconds` |
//! | `/file/NAME` | `config.json`, `summary.json`, `metrics.csv`, `psnr_steps.svg`, `psnr_seconds.svg` of the run directory |
//!
//! Anything else is 404; a malformed or out-of-range query is 400 with the reason. Only the
//! files named above are ever read, so no path in a URL reaches the file system.

use std::io::Cursor;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use camera::{Intrinsics, Pose};

use crate::data::Run;
use crate::views;

/// The page.
pub const PAGE: &str = include_str!("view/page.html");

/// Files of the run directory the page may fetch.
pub const FILES: [&str; 5] = [
    "config.json",
    "summary.json",
    "metrics.csv",
    "psnr_steps.svg",
    "psnr_seconds.svg",
];

/// The widest frame the page may ask for.
pub const MAX_WIDTH: u32 = 1024;

/// An answer: status, content type, body, and the seconds a render took.
#[derive(Debug, Clone, PartialEq)]
pub struct Answer {
    /// HTTP status.
    pub status: u16,
    /// `Content-Type`.
    pub content_type: &'static str,
    /// The body.
    pub body: Vec<u8>,
    /// Seconds the render took (renders only).
    pub render_seconds: Option<f64>,
}

impl Answer {
    fn text(status: u16, text: impl Into<String>) -> Answer {
        Answer {
            status,
            content_type: "text/plain; charset=utf-8",
            body: text.into().into_bytes(),
            render_seconds: None,
        }
    }
}

/// A trained run ready to be looked at.
pub struct Viewer<'a> {
    run: &'a Run,
    intrinsics: Intrinsics,
    near: f32,
    far: f32,
    start: [f32; 3],
}

impl<'a> Viewer<'a> {
    /// The viewer of `run`, whose training split `train` gives the intrinsics and the starting
    /// camera; depth pictures span `near..far`.
    pub fn new(run: &'a Run, train: &scene::Split, near: f32, far: f32) -> Result<Viewer<'a>> {
        let poses = train.poses();
        let first = poses.first().context("the training split has no cameras")?;
        let (radius, elevation) = Pose::mean_orbit(poses)?;
        let [x, y, _] = first.origin();
        let start = [y.atan2(x).to_degrees(), elevation.to_degrees(), radius];
        anyhow::ensure!(
            start[2].is_finite() && start[2] > 0.0,
            "the training cameras are all at the origin: no orbit to start from"
        );
        Ok(Viewer {
            run,
            intrinsics: *train.intrinsics(),
            near,
            far,
            start,
        })
    }

    /// The answer to a GET of `url` (path and query).
    pub fn respond(&self, url: &str) -> Answer {
        let (path, query) = url.split_once('?').unwrap_or((url, ""));
        match path {
            "/" | "/index.html" => Answer {
                status: 200,
                content_type: "text/html; charset=utf-8",
                body: PAGE.as_bytes().to_vec(),
                render_seconds: None,
            },
            "/info" => Answer {
                status: 200,
                content_type: "application/json",
                body: self.info().to_string().into_bytes(),
                render_seconds: None,
            },
            "/render" => match parse_query(query).and_then(|q| self.render(&q)) {
                Ok(a) => a,
                Err(e) => Answer::text(400, format!("{e:#}")),
            },
            _ => match path.strip_prefix("/file/") {
                Some(name) if FILES.contains(&name) => {
                    match std::fs::read(self.run.dir.join(name)) {
                        Ok(body) => Answer {
                            status: 200,
                            content_type: content_type(name),
                            body,
                            render_seconds: None,
                        },
                        Err(_) => Answer::text(404, format!("the run has no {name}")),
                    }
                }
                _ => Answer::text(404, format!("no such page: {path}")),
            },
        }
    }

    fn info(&self) -> serde_json::Value {
        let k = &self.intrinsics;
        let model = &self.run.checkpoint.model;
        serde_json::json!({
            "run": self.run.dir.display().to_string(),
            "step": self.run.checkpoint.step,
            "width": k.width(),
            "height": k.height(),
            "azimuth": self.start[0],
            "elevation": self.start[1],
            "radius": self.start[2],
            "near": self.near,
            "far": self.far,
            "description": format!(
                "{}\nstep {}, {} parameters, {}\n{}x{} training images, depth {:.2} to {:.2}",
                self.run.data.path.display(),
                self.run.checkpoint.step,
                model.num_params(),
                model.sampling_description(),
                k.width(),
                k.height(),
                self.near,
                self.far
            ),
        })
    }

    /// The camera of a query.
    pub fn pose(q: &Query) -> Result<Pose> {
        let (az, el) = (q.azimuth.to_radians(), q.elevation.to_radians());
        let eye = [
            q.radius * el.cos() * az.cos(),
            q.radius * el.cos() * az.sin(),
            q.radius * el.sin(),
        ];
        Ok(Pose::look_at(eye, [0.0; 3], [0.0, 0.0, 1.0])?)
    }

    fn render(&self, q: &Query) -> Result<Answer> {
        let t0 = Instant::now();
        let k = &self.intrinsics;
        let s = q.width as f32 / k.width() as f32;
        let h = ((k.height() as f32 * s).round() as u32).max(1);
        let scaled = Intrinsics::new(k.fx() * s, k.fy() * s, k.cx() * s, k.cy() * s, q.width, h)?;
        let rays = camera::image_rays(&scaled, &Viewer::pose(q)?);
        let image = self
            .run
            .checkpoint
            .model
            .render_image_rays(q.width, h, &rays)?;
        let picture = if q.depth {
            views::depth_image(&image, Some((self.near, self.far)))?
        } else {
            formats::rgb_f32_to_image(&image.rays.rgb, q.width as usize, h as usize)?
        };
        let mut png = Cursor::new(Vec::new());
        image::DynamicImage::ImageRgb8(picture).write_to(&mut png, image::ImageFormat::Png)?;
        Ok(Answer {
            status: 200,
            content_type: "image/png",
            body: png.into_inner(),
            render_seconds: Some(t0.elapsed().as_secs_f64()),
        })
    }
}

fn content_type(name: &str) -> &'static str {
    match name.rsplit('.').next() {
        Some("json") => "application/json",
        Some("svg") => "image/svg+xml",
        Some("csv") => "text/csv; charset=utf-8",
        _ => "application/octet-stream",
    }
}

/// A `/render` query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Query {
    /// Degrees about +z from +x.
    pub azimuth: f32,
    /// Degrees above the xy plane, in [-89, 89].
    pub elevation: f32,
    /// Distance from the origin, > 0.
    pub radius: f32,
    /// Frame width in pixels, 8..=[`MAX_WIDTH`] (the height keeps the training aspect).
    pub width: u32,
    /// Depth instead of colour.
    pub depth: bool,
}

/// Parses `az=..&el=..&r=..&w=..&depth=0|1` (every key required but `depth`).
pub fn parse_query(q: &str) -> Result<Query> {
    let get = |key: &str| {
        q.split('&')
            .filter_map(|kv| kv.split_once('='))
            .find(|(k, _)| *k == key)
            .map(|(_, v)| v)
    };
    let num = |key: &str| -> Result<f32> {
        let v = get(key).with_context(|| format!("`{key}` is missing"))?;
        v.parse::<f32>()
            .ok()
            .filter(|x| x.is_finite())
            .with_context(|| format!("`{key}` must be a finite number, got `{v}`"))
    };
    let (azimuth, elevation, radius) = (num("az")?, num("el")?, num("r")?);
    anyhow::ensure!(
        (-89.0..=89.0).contains(&elevation),
        "`el` must be in [-89, 89], got {elevation}"
    );
    anyhow::ensure!(radius > 0.0, "`r` must be > 0, got {radius}");
    let w = get("w").context("`w` is missing")?;
    let width = w
        .parse::<u32>()
        .ok()
        .filter(|w| (8..=MAX_WIDTH).contains(w))
        .with_context(|| format!("`w` must be an integer in 8..={MAX_WIDTH}, got `{w}`"))?;
    let depth = match get("depth") {
        None | Some("0") => false,
        Some("1") => true,
        Some(v) => anyhow::bail!("`depth` must be 0 or 1, got `{v}`"),
    };
    Ok(Query {
        azimuth,
        elevation,
        radius,
        width,
        depth,
    })
}

/// Serves `viewer` at `addr` (e.g. `127.0.0.1:8000`; port 0 picks a free one) until `stop()`
/// answers true (checked every 200 ms); `ready(address)` is called once it listens. One request
/// at a time (a render uses every thread already).
pub fn serve(
    viewer: &Viewer<'_>,
    addr: &str,
    stop: &dyn Fn() -> bool,
    ready: impl FnOnce(SocketAddr),
) -> Result<()> {
    let server = tiny_http::Server::http(addr)
        .map_err(|e| anyhow::anyhow!("cannot listen on {addr}: {e}"))?;
    let bound = server
        .server_addr()
        .to_ip()
        .context("the server listens on an IP address")?;
    ready(bound);
    while !stop() {
        let Some(request) = server.recv_timeout(Duration::from_millis(200))? else {
            continue;
        };
        let a = if *request.method() == tiny_http::Method::Get {
            viewer.respond(request.url())
        } else {
            Answer::text(405, "only GET")
        };
        let mut response = tiny_http::Response::from_data(a.body).with_status_code(a.status);
        let header = |k: &str, v: &str| tiny_http::Header::from_bytes(k.as_bytes(), v.as_bytes());
        if let Ok(h) = header("Content-Type", a.content_type) {
            response.add_header(h);
        }
        if let Some(Ok(h)) = a
            .render_seconds
            .map(|s| header("X-Render-Seconds", &format!("{s:.3}")))
        {
            response.add_header(h);
        }
        if let Ok(h) = header("Cache-Control", "no-store") {
            response.add_header(h);
        }
        // A client that went away is not the server's failure.
        let _ = request.respond(response);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn queries_are_checked() {
        let q = parse_query("az=10&el=20.5&r=4&w=64&depth=1").unwrap();
        assert_eq!(
            (q.azimuth, q.elevation, q.radius, q.width, q.depth),
            (10.0, 20.5, 4.0, 64, true)
        );
        assert!(!parse_query("az=1&el=2&r=3&w=8").unwrap().depth);
        for (bad, needle) in [
            ("el=1&r=1&w=8", "`az` is missing"),
            ("az=x&el=1&r=1&w=8", "`az` must be a finite number"),
            ("az=NaN&el=1&r=1&w=8", "finite"),
            ("az=1&el=90&r=1&w=8", "[-89, 89]"),
            ("az=1&el=1&r=0&w=8", "`r` must be > 0"),
            ("az=1&el=1&r=1&w=4", "8..=1024"),
            ("az=1&el=1&r=1&w=5000", "8..=1024"),
            ("az=1&el=1&r=1&w=8&depth=yes", "`depth` must be 0 or 1"),
        ] {
            let e = format!("{:#}", parse_query(bad).unwrap_err());
            assert!(e.contains(needle), "{bad}: {e}");
        }
    }

    #[test]
    fn the_camera_looks_at_the_origin_from_its_orbit() {
        let q = Query {
            azimuth: 90.0,
            elevation: 30.0,
            radius: 4.0,
            width: 8,
            depth: false,
        };
        let p = Viewer::pose(&q).unwrap();
        let o = p.origin();
        assert!(o[0].abs() < 1e-5 && (o[1] - 4.0 * 30f32.to_radians().cos()).abs() < 1e-5);
        assert!((o[2] - 2.0).abs() < 1e-5);
        let f = p.forward();
        let len = (o.iter().map(|v| v * v).sum::<f32>()).sqrt();
        for a in 0..3 {
            assert!((f[a] + o[a] / len).abs() < 1e-5, "looks at the origin");
        }
    }
}
