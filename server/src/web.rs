//! The dashboard (`web/`), embedded in the binary so that a fresh build serves it with no extra
//! step and nothing is fetched at run time.

use axum::Router;
use axum::http::header::{CACHE_CONTROL, CONTENT_TYPE};
use axum::response::IntoResponse;
use axum::routing::get;

/// `(file name, MIME type, contents)` of every file `web/FILES` lists.
const FILES: &[(&str, &str, &str)] = &[
    (
        "index.html",
        "text/html; charset=utf-8",
        include_str!("../../web/index.html"),
    ),
    (
        "app.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/app.js"),
    ),
    (
        "state.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/state.js"),
    ),
    (
        "ui.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/ui.js"),
    ),
    (
        "telemetry.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/telemetry.js"),
    ),
    (
        "frame.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/frame.js"),
    ),
    (
        "robots.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/robots.js"),
    ),
    (
        "missions.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/missions.js"),
    ),
    (
        "sea.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/sea.js"),
    ),
    (
        "drafting.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/drafting.js"),
    ),
    (
        "replay.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/replay.js"),
    ),
    (
        "scene.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/scene.js"),
    ),
    (
        "basemap.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/basemap.js"),
    ),
    (
        "api.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/api.js"),
    ),
    (
        "map.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/map.js"),
    ),
    (
        "fleet.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/fleet.js"),
    ),
    (
        "charts.js",
        "text/javascript; charset=utf-8",
        include_str!("../../web/charts.js"),
    ),
    (
        "style.css",
        "text/css; charset=utf-8",
        include_str!("../../web/style.css"),
    ),
];

fn file(mime: &'static str, body: &'static str) -> impl IntoResponse {
    ([(CONTENT_TYPE, mime), (CACHE_CONTROL, "no-cache")], body)
}

/// `/` and `/<file>` for each embedded file.
pub fn router<S: Clone + Send + Sync + 'static>() -> Router<S> {
    let mut r = Router::new();
    for &(name, mime, body) in FILES {
        let handler = move || async move { file(mime, body) };
        if name == "index.html" {
            r = r.route("/", get(handler));
        }
        r = r.route(&format!("/{name}"), get(handler));
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_listed_file_is_embedded() {
        let listed: Vec<(String, String)> = include_str!("../../web/FILES")
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| {
                let (n, m) = l.split_once(' ').unwrap();
                (n.to_string(), m.to_string())
            })
            .collect();
        let embedded: Vec<(String, String)> = FILES
            .iter()
            .map(|(n, m, _)| (n.to_string(), m.to_string()))
            .collect();
        assert_eq!(listed, embedded, "web/FILES and server/src/web.rs disagree");
    }

    #[test]
    fn no_external_urls_in_the_page() {
        for (name, _, body) in FILES {
            for needle in ["http://", "https://", "//cdn", "googleapis"] {
                assert!(!body.contains(needle), "{name} refers to {needle}");
            }
        }
    }
}
