//! The basemap (`--tiles`): `GET /basemap`, the MBTiles tiles at `GET /tiles/{z}/{x}/{y}`, the
//! start-up checks of a bad file or template, and a GeoJSON mission's `geo_origin`.
#![allow(clippy::unwrap_used, clippy::expect_used)]

mod common;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use common::fake_fleet;
use common::test_app::{HOME, TestApp, config, mission_body, tmp_db};
use serde_json::{Value, json};
use skimmer_server::basemap::Basemap;

const PNG: &[u8] = b"\x89PNG\r\n\x1a\n";
const JPEG: &[u8] = &[0xff, 0xd8, 0xff, 0xe0];

/// A tile's bytes: the image signature, then a marker naming the tile.
fn tile_bytes(magic: &[u8], marker: &str) -> Vec<u8> {
    [magic, marker.as_bytes()].concat()
}

/// An MBTiles file at `path`: `metadata` (unless `meta` is None) and `tiles` (z, x, tms_row, data).
fn mbtiles(path: &Path, meta: Option<&[(&str, &str)]>, tiles: &[(i64, i64, i64, Vec<u8>)]) {
    let _ = std::fs::remove_file(path);
    let c = rusqlite::Connection::open(path).unwrap();
    c.execute_batch(
        "CREATE TABLE tiles (zoom_level INTEGER, tile_column INTEGER, tile_row INTEGER, tile_data BLOB);
         CREATE UNIQUE INDEX tile_index ON tiles (zoom_level, tile_column, tile_row);",
    )
    .unwrap();
    if let Some(meta) = meta {
        c.execute_batch("CREATE TABLE metadata (name TEXT, value TEXT);")
            .unwrap();
        for (k, v) in meta {
            c.execute("INSERT INTO metadata VALUES (?1, ?2)", [k, v])
                .unwrap();
        }
    }
    for (z, x, row, data) in tiles {
        c.execute(
            "INSERT INTO tiles VALUES (?1, ?2, ?3, ?4)",
            rusqlite::params![z, x, row, data],
        )
        .unwrap();
    }
}

fn dir(name: &str) -> PathBuf {
    tmp_db(&format!("basemap-{name}"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// `GET p` of the app: status, headers, bytes.
async fn get_raw(t: &TestApp, p: &str) -> (u16, reqwest::header::HeaderMap, Vec<u8>) {
    let r = t.http.get(t.url(p)).send().await.unwrap();
    let (s, h) = (r.status().as_u16(), r.headers().clone());
    (s, h, r.bytes().await.unwrap().to_vec())
}

async fn app_with(name: &str, basemap: Option<Basemap>) -> (TestApp, fake_fleet::Fake) {
    let mut fake = fake_fleet::start(2, HOME, 30.0, false);
    let mut c = config(name);
    c.basemap = basemap.map(Arc::new);
    let t = TestApp::start(c, &mut fake).await;
    (t, fake)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_mbtiles_file_is_served_tile_by_tile_with_its_rows_flipped() {
    let d = dir("served");
    let f = d.join("t.mbtiles");
    mbtiles(
        &f,
        Some(&[
            ("name", "test chart"),
            ("format", "png"),
            ("minzoom", "1"),
            ("maxzoom", "2"),
            ("bounds", "129.03,35.07,129.05,35.09"),
            ("attribution", "test tiles"),
        ]),
        &[
            (1, 0, 0, tile_bytes(PNG, "z1 x0 tms0")),
            // zoom 2 has rows 0..=3: TMS row 0 is the southmost, XYZ row 3
            (2, 1, 0, tile_bytes(PNG, "z2 x1 tms0")),
            (2, 1, 3, tile_bytes(PNG, "z2 x1 tms3")),
            // a JPEG in a PNG file is sent as what it is
            (2, 3, 1, tile_bytes(JPEG, "z2 x3 tms1")),
        ],
    );
    let (t, _fake) = app_with(
        "served",
        Some(Basemap::open(f.to_str().unwrap(), None).unwrap()),
    )
    .await;

    let (s, b) = t.get("/basemap").await;
    assert_eq!(s, 200, "{b}");
    assert_eq!(
        b,
        json!({"tiles": "/api/v1/tiles/{z}/{x}/{y}", "source": "mbtiles", "min_zoom": 1,
            "max_zoom": 2, "attribution": "test tiles", "bounds": [129.03, 35.07, 129.05, 35.09]})
    );

    for (p, want) in [
        ("/tiles/2/1/3", "z2 x1 tms0"),
        ("/tiles/2/1/0", "z2 x1 tms3"),
        ("/tiles/1/0/1", "z1 x0 tms0"),
    ] {
        let (s, h, body) = get_raw(&t, p).await;
        assert_eq!(s, 200, "{p}");
        assert_eq!(h["content-type"], "image/png", "{p}");
        assert_eq!(h["cache-control"], "public, max-age=3600", "{p}");
        assert_eq!(body, tile_bytes(PNG, want), "{p}");
    }
    let (s, h, body) = get_raw(&t, "/tiles/2/3/2").await;
    assert_eq!(
        (s, &h["content-type"]),
        (200, &"image/jpeg".parse().unwrap())
    );
    assert_eq!(body, tile_bytes(JPEG, "z2 x3 tms1"));

    // a tile the file lacks, outside the zoom's grid, past zoom 24, malformed: a JSON 404
    for p in [
        "/tiles/2/2/2",
        "/tiles/0/0/0",
        "/tiles/2/4/0",
        "/tiles/2/0/4",
        "/tiles/25/0/0",
        "/tiles/a/0/0",
        "/tiles/2/-1/0",
        "/tiles/2/1/3.png",
        "/tiles/2/99999999999999999999999/0",
    ] {
        let (s, b) = t.get(p).await;
        assert_eq!(s, 404, "{p}: {b}");
        assert_eq!(b["error"]["code"], "not_found", "{p}: {b}");
    }
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_tiles_there_is_no_basemap_and_no_tile() {
    let (t, _fake) = app_with("none", None).await;
    let (s, b) = t.get("/basemap").await;
    assert_eq!(s, 200);
    assert_eq!(
        b,
        json!({"tiles": null, "source": null, "min_zoom": null, "max_zoom": null,
            "attribution": null, "bounds": null})
    );
    let (s, b) = t.get("/tiles/0/0/0").await;
    assert_eq!((s, &b["error"]["code"]), (404, &json!("not_found")), "{b}");
    t.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_xyz_template_is_for_the_browser_to_fetch() {
    let b = Basemap::open(
        "https://tile.example.org/{z}/{x}/{y}.png",
        Some("© the example".into()),
    )
    .unwrap();
    let (t, _fake) = app_with("xyz", Some(b)).await;
    let (s, b) = t.get("/basemap").await;
    assert_eq!(s, 200);
    assert_eq!(
        b,
        json!({"tiles": "https://tile.example.org/{z}/{x}/{y}.png", "source": "xyz",
            "min_zoom": 0, "max_zoom": 19, "attribution": "© the example", "bounds": null})
    );
    let (s, _) = t.get("/tiles/0/0/0").await;
    assert_eq!(s, 404);
    t.stop().await;
}

#[test]
fn what_the_metadata_lacks_comes_from_the_tiles() {
    let d = dir("sniffed");
    let f = d.join("t.mbtiles");
    mbtiles(
        &f,
        None,
        &[
            (3, 0, 0, tile_bytes(JPEG, "a")),
            (5, 0, 0, tile_bytes(JPEG, "b")),
        ],
    );
    let b = Basemap::open(f.to_str().unwrap(), Some("from the flag".into())).unwrap();
    assert_eq!((b.min_zoom, b.max_zoom, b.bounds), (3, 5, None));
    assert_eq!(b.attribution.as_deref(), Some("from the flag"));
    let tile = b.tile(5, 0, 31).unwrap().unwrap();
    assert_eq!(tile.mime, "image/jpeg");
    assert_eq!(b.tile(5, 0, 0).unwrap(), None);
}

#[test]
fn a_bad_file_or_template_is_a_startup_error() {
    let d = dir("bad");
    let text = d.join("notes.mbtiles");
    std::fs::write(&text, "these are not tiles, this is not SQLite ".repeat(40)).unwrap();
    let no_tiles = d.join("no-tiles.mbtiles");
    {
        let c = rusqlite::Connection::open(&no_tiles).unwrap();
        c.execute_batch("CREATE TABLE metadata (name TEXT, value TEXT);")
            .unwrap();
    }
    let pbf = d.join("vector.mbtiles");
    mbtiles(
        &pbf,
        Some(&[("format", "pbf")]),
        &[(0, 0, 0, b"\x1f\x8b vector".to_vec())],
    );
    let empty = d.join("empty.mbtiles");
    mbtiles(&empty, Some(&[("format", "png")]), &[]);
    let bad_zoom = d.join("zoom.mbtiles");
    mbtiles(
        &bad_zoom,
        Some(&[("format", "png"), ("maxzoom", "30")]),
        &[(0, 0, 0, tile_bytes(PNG, ""))],
    );
    let bad_bounds = d.join("bounds.mbtiles");
    mbtiles(
        &bad_bounds,
        Some(&[("format", "png"), ("bounds", "west,south")]),
        &[(0, 0, 0, tile_bytes(PNG, ""))],
    );
    let missing = d.join("missing.mbtiles");
    for (arg, want) in [
        (&text, "not an SQLite database"),
        (&no_tiles, "no `tiles` table"),
        (&pbf, "unknown tile format \"pbf\""),
        (&empty, "the tiles table is empty"),
        (&bad_zoom, "maxzoom 30 is not within 0..=24"),
        (&bad_bounds, "metadata bounds \"west,south\""),
        (&missing, "no such file"),
    ] {
        let e = format!(
            "{:#}",
            Basemap::open(arg.to_str().unwrap(), None).unwrap_err()
        );
        assert!(e.contains(want), "{}: {e}", arg.display());
        assert!(e.starts_with("--tiles "), "{e}");
    }
    let e = Basemap::open("https://tile.example.org/{z}/{y}.png", None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("must contain {z}, {x} and {y}; it lacks {x}"),
        "{e}"
    );

    // the mothership stops before it binds a port or spawns a worker, with one line
    let run = |arg: &Path| {
        std::process::Command::new(env!("CARGO_BIN_EXE_mothership"))
            .args(["--port", "0", "--db"])
            .arg(d.join("m.db"))
            .arg("--tiles")
            .arg(arg)
            .output()
            .unwrap()
    };
    for (arg, want) in [
        (text.as_path(), "not an SQLite database"),
        (
            Path::new("https://tile.example.org/{z}/{x}.png"),
            "lacks {y}",
        ),
    ] {
        let out = run(arg);
        assert_eq!(out.status.code(), Some(1), "{}", arg.display());
        let err = String::from_utf8_lossy(&out.stderr);
        let last = err.lines().last().unwrap_or_default();
        assert!(
            last.starts_with("error: --tiles") && last.contains(want),
            "{err}"
        );
        assert!(String::from_utf8_lossy(&out.stdout).is_empty());
    }
    // --help explains it
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mothership"))
        .arg("--help")
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&out.stdout);
    assert!(
        help.contains("--tiles <URL_TEMPLATE|FILE>") && help.contains("MBTiles"),
        "{help}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_geojson_mission_says_where_its_frame_is_on_the_earth() {
    let (t, _fake) = app_with("geo", None).await;
    let map: Value =
        serde_json::from_str(include_str!("../../examples/maps/busan-harbour.geojson")).unwrap();
    let (s, geo) = t
        .post("/missions", &json!({"map": map, "fleet": ["r1"]}))
        .await;
    assert_eq!(s, 201, "{geo}");
    let (s, local) = t.post("/missions", &mission_body()).await;
    assert_eq!(s, 201, "{local}");
    let (_, d) = t.get(&format!("/missions/{}", geo["id"])).await;
    assert_eq!(d["geo_origin"], json!([129.04, 35.08]), "{d}");
    let (_, d) = t.get(&format!("/missions/{}", local["id"])).await;
    assert!(d.get("geo_origin").is_none(), "{d}");
    // and the document says so, with the tiles' parameters
    let (_, doc) = t.get("/openapi.json").await;
    let g = &doc["components"]["schemas"]["MissionDetail"]["allOf"][1]["properties"]["geo_origin"];
    assert_eq!(
        (&g["minItems"], &g["maxItems"]),
        (&json!(2), &json!(2)),
        "{g}"
    );
    let params = doc["paths"]["/api/v1/tiles/{z}/{x}/{y}"]["get"]["parameters"]
        .as_array()
        .unwrap();
    let z = params.iter().find(|p| p["name"] == "z").unwrap();
    assert_eq!(
        (&z["schema"]["minimum"], &z["schema"]["maximum"]),
        (&json!(0), &json!(24))
    );
    let tile = &doc["paths"]["/api/v1/tiles/{z}/{x}/{y}"]["get"]["responses"];
    for mime in ["image/png", "image/jpeg", "image/webp"] {
        assert!(tile["200"]["content"].get(mime).is_some(), "{tile}");
    }
    assert!(
        tile["404"]["content"]["application/json"].is_object(),
        "{tile}"
    );
    t.stop().await;
}
