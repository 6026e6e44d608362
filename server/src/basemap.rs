//! The optional basemap the dashboard draws under the fleet for missions in WGS 84
//! (`mothership --tiles`): either an XYZ tile URL template, which the browser fetches itself, or a
//! local MBTiles file (SQLite: `tiles(zoom_level, tile_column, tile_row, tile_data)` with TMS row
//! numbering, `metadata(name, value)`), whose tiles the mothership serves at
//! `/api/v1/tiles/{z}/{x}/{y}`.
//!
//! Everything about the source is checked once, at start ([`Basemap::open`]), so that a bad file or
//! template is one line on the command line and not a map that stays blank.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::{Context, bail, ensure};
use rusqlite::{Connection, OpenFlags, OptionalExtension};

/// The highest zoom level served (and stated in the OpenAPI document).
pub const MAX_ZOOM: u8 = 24;
/// The zoom range of an XYZ template (the usual range of raster tile servers).
pub const XYZ_ZOOMS: (u8, u8) = (0, 19);
/// What the dashboard asks for the tiles of an MBTiles file.
pub const TILE_ROUTE: &str = "/api/v1/tiles/{z}/{x}/{y}";

/// A raster tile format.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TileFormat {
    /// PNG
    Png,
    /// JPEG
    Jpeg,
    /// WebP
    Webp,
}

impl TileFormat {
    /// The MIME type.
    pub fn mime(self) -> &'static str {
        match self {
            TileFormat::Png => "image/png",
            TileFormat::Jpeg => "image/jpeg",
            TileFormat::Webp => "image/webp",
        }
    }

    /// The format of the MBTiles metadata's `format` value (`png`, `jpg`, `jpeg`, `webp`).
    pub fn from_name(s: &str) -> Option<TileFormat> {
        match s.trim().to_ascii_lowercase().as_str() {
            "png" => Some(TileFormat::Png),
            "jpg" | "jpeg" => Some(TileFormat::Jpeg),
            "webp" => Some(TileFormat::Webp),
            _ => None,
        }
    }

    /// The format of an image, by its first bytes.
    pub fn sniff(b: &[u8]) -> Option<TileFormat> {
        if b.starts_with(b"\x89PNG\r\n\x1a\n") {
            Some(TileFormat::Png)
        } else if b.starts_with(&[0xff, 0xd8, 0xff]) {
            Some(TileFormat::Jpeg)
        } else if b.len() >= 12 && &b[..4] == b"RIFF" && &b[8..12] == b"WEBP" {
            Some(TileFormat::Webp)
        } else {
            None
        }
    }
}

/// Where the tiles come from.
#[derive(Debug)]
pub enum Source {
    /// an XYZ URL template with `{z}`, `{x}` and `{y}`, fetched by the browser
    Xyz {
        /// the template
        template: String,
    },
    /// an MBTiles file, read by the mothership
    MbTiles {
        /// the file
        path: PathBuf,
        /// read-only; used from blocking threads only
        conn: Mutex<Connection>,
        /// the file's tile format
        format: TileFormat,
    },
}

/// A basemap, checked.
#[derive(Debug)]
pub struct Basemap {
    /// where the tiles come from
    pub source: Source,
    /// lowest zoom level with tiles
    pub min_zoom: u8,
    /// highest zoom level with tiles
    pub max_zoom: u8,
    /// the text to show with the tiles (the data's licence)
    pub attribution: Option<String>,
    /// the area covered, `[west, south, east, north]` [deg], when known
    pub bounds: Option<[f64; 4]>,
}

/// A tile: its bytes and MIME type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tile {
    /// the image
    pub data: Vec<u8>,
    /// its MIME type
    pub mime: &'static str,
}

/// Whether `arg` of `--tiles` is meant as a URL template rather than a file.
fn looks_like_template(arg: &str) -> bool {
    arg.starts_with("http://")
        || arg.starts_with("https://")
        || ["{z}", "{x}", "{y}"].iter().any(|p| arg.contains(p))
}

impl Basemap {
    /// Opens `--tiles ARG`: an XYZ URL template (`http(s)://…/{z}/{x}/{y}.png`, or a path on this
    /// origin starting with `/`) or an MBTiles file. `attribution` (`--tiles-attribution`)
    /// replaces the file's.
    pub fn open(arg: &str, attribution: Option<String>) -> anyhow::Result<Basemap> {
        let attribution = attribution.filter(|a| !a.trim().is_empty());
        if looks_like_template(arg) {
            return Basemap::xyz(arg, attribution);
        }
        let mut b = Basemap::mbtiles(Path::new(arg))
            .with_context(|| format!("--tiles {arg}: not a usable MBTiles file"))?;
        if attribution.is_some() {
            b.attribution = attribution;
        }
        Ok(b)
    }

    /// An XYZ URL template.
    pub fn xyz(template: &str, attribution: Option<String>) -> anyhow::Result<Basemap> {
        let missing: Vec<&str> = ["{z}", "{x}", "{y}"]
            .into_iter()
            .filter(|p| !template.contains(p))
            .collect();
        ensure!(
            missing.is_empty(),
            "--tiles {template}: a tile URL template must contain {{z}}, {{x}} and {{y}}; it lacks {}",
            missing.join(", ")
        );
        ensure!(
            template.starts_with("http://")
                || template.starts_with("https://")
                || (template.starts_with('/') && !template.starts_with("//")),
            "--tiles {template}: a tile URL template must start with http://, https:// or / (a path on this server)"
        );
        ensure!(
            !template
                .chars()
                .any(|c| c.is_whitespace() || c.is_control()),
            "--tiles {template}: a tile URL template must not contain spaces or control characters"
        );
        Ok(Basemap {
            source: Source::Xyz {
                template: template.to_string(),
            },
            min_zoom: XYZ_ZOOMS.0,
            max_zoom: XYZ_ZOOMS.1,
            attribution,
            bounds: None,
        })
    }

    /// An MBTiles file: a read-only SQLite database with a `tiles` table (or view) of raster
    /// tiles (PNG, JPEG or WebP) and, optionally, `metadata` (`format`, `minzoom`, `maxzoom`,
    /// `bounds`, `attribution`; what it lacks is taken from the tiles).
    pub fn mbtiles(path: &Path) -> anyhow::Result<Basemap> {
        ensure!(path.is_file(), "no such file");
        let conn = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .context("cannot open it")?;
        let has = |name: &str| -> anyhow::Result<bool> {
            conn.query_row(
                "SELECT count(*) FROM sqlite_master WHERE type IN ('table', 'view') AND name = ?1",
                [name],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n > 0)
            .context("not an SQLite database")
        };
        ensure!(
            has("tiles")?,
            "no `tiles` table (an MBTiles file has tiles(zoom_level, tile_column, tile_row, tile_data))"
        );
        let meta = |name: &str| -> anyhow::Result<Option<String>> {
            if !has("metadata")? {
                return Ok(None);
            }
            conn.query_row("SELECT value FROM metadata WHERE name = ?1", [name], |r| {
                r.get::<_, Option<String>>(0)
            })
            .optional()
            .map(Option::flatten)
            .with_context(|| format!("reading metadata {name}"))
        };
        let first: Option<Vec<u8>> = conn
            .query_row(
                "SELECT tile_data FROM tiles WHERE tile_data IS NOT NULL LIMIT 1",
                [],
                |r| r.get(0),
            )
            .optional()
            .context("reading the tiles table (zoom_level, tile_column, tile_row, tile_data)")?;
        let Some(first) = first else {
            bail!("the tiles table is empty");
        };
        let format = match meta("format")? {
            Some(f) => TileFormat::from_name(&f).with_context(|| {
                format!("unknown tile format {f:?}: only raster tiles, png, jpg or webp")
            })?,
            None => TileFormat::sniff(&first).context(
                "no format in the metadata, and the tiles are not PNG, JPEG or WebP images",
            )?,
        };
        let (lo, hi): (Option<i64>, Option<i64>) = conn
            .query_row(
                "SELECT min(zoom_level), max(zoom_level) FROM tiles",
                [],
                |r| Ok((r.get(0)?, r.get(1)?)),
            )
            .context("reading the tiles' zoom levels")?;
        let zoom = |name: &str, of_tiles: Option<i64>| -> anyhow::Result<u8> {
            let z = match meta(name)? {
                Some(v) => v
                    .trim()
                    .parse::<i64>()
                    .with_context(|| format!("metadata {name} {v:?} is not an integer"))?,
                None => of_tiles.context("the tiles have no zoom_level")?,
            };
            u8::try_from(z)
                .ok()
                .filter(|&z| z <= MAX_ZOOM)
                .with_context(|| format!("{name} {z} is not within 0..={MAX_ZOOM}"))
        };
        let (min_zoom, max_zoom) = (zoom("minzoom", lo)?, zoom("maxzoom", hi)?);
        ensure!(
            min_zoom <= max_zoom,
            "minzoom {min_zoom} is above maxzoom {max_zoom}"
        );
        let bounds = match meta("bounds")? {
            None => None,
            Some(v) => Some(parse_bounds(&v).with_context(|| {
                format!("metadata bounds {v:?} is not \"west,south,east,north\" in degrees")
            })?),
        };
        let attribution = meta("attribution")?.filter(|a| !a.trim().is_empty());
        Ok(Basemap {
            source: Source::MbTiles {
                path: path.to_path_buf(),
                conn: Mutex::new(conn),
                format,
            },
            min_zoom,
            max_zoom,
            attribution,
            bounds,
        })
    }

    /// `"xyz"` or `"mbtiles"`.
    pub fn kind(&self) -> &'static str {
        match self.source {
            Source::Xyz { .. } => "xyz",
            Source::MbTiles { .. } => "mbtiles",
        }
    }

    /// The URL template the browser fetches tiles with.
    pub fn tiles_url(&self) -> &str {
        match &self.source {
            Source::Xyz { template } => template,
            Source::MbTiles { .. } => TILE_ROUTE,
        }
    }

    /// One line for the log.
    pub fn describe(&self) -> String {
        match &self.source {
            Source::Xyz { template } => format!("XYZ tiles from {template}"),
            Source::MbTiles { path, format, .. } => format!(
                "MBTiles {} ({}, zoom {}..={})",
                path.display(),
                format.mime(),
                self.min_zoom,
                self.max_zoom
            ),
        }
    }

    /// Tile `(z, x, y)` (XYZ numbering, y from the north) of the MBTiles file; `None` when the
    /// file has none there, the coordinates are outside zoom `z`'s grid, or the source is not a
    /// file. Blocking: call it from a blocking thread.
    pub fn tile(&self, z: u8, x: u64, y: u64) -> anyhow::Result<Option<Tile>> {
        let Source::MbTiles { conn, format, .. } = &self.source else {
            return Ok(None);
        };
        if z > MAX_ZOOM || x >= 1 << z || y >= 1 << z {
            return Ok(None);
        }
        let tms_row = (1u64 << z) - 1 - y;
        let conn = conn
            .lock()
            .map_err(|_| anyhow::anyhow!("the MBTiles connection is poisoned"))?;
        let data: Option<Vec<u8>> = conn
            .prepare_cached(
                "SELECT tile_data FROM tiles WHERE zoom_level = ?1 AND tile_column = ?2 AND tile_row = ?3",
            )?
            .query_row(
                rusqlite::params![i64::from(z), x as i64, tms_row as i64],
                |r| r.get(0),
            )
            .optional()?;
        Ok(data.map(|data| Tile {
            mime: TileFormat::sniff(&data).unwrap_or(*format).mime(),
            data,
        }))
    }
}

/// `"west,south,east,north"` [deg].
fn parse_bounds(v: &str) -> Option<[f64; 4]> {
    let n: Vec<f64> = v
        .split(',')
        .map(|s| s.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()?;
    let [w, s, e, nn]: [f64; 4] = n.try_into().ok()?;
    let ok = (-180.0..=180.0).contains(&w)
        && (-180.0..=180.0).contains(&e)
        && (-90.0..=90.0).contains(&s)
        && (-90.0..=90.0).contains(&nn)
        && s <= nn;
    ok.then_some([w, s, e, nn])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_template_needs_every_placeholder_and_a_scheme() {
        let b = Basemap::open("https://tile.example.org/{z}/{x}/{y}.png", None).unwrap();
        assert_eq!(b.kind(), "xyz");
        assert_eq!(b.tiles_url(), "https://tile.example.org/{z}/{x}/{y}.png");
        assert_eq!((b.min_zoom, b.max_zoom), XYZ_ZOOMS);
        let e = Basemap::open("https://tile.example.org/{z}/{x}.png", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lacks {y}"), "{e}");
        let e = Basemap::open("https://tile.example.org/tiles.png", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("lacks {z}, {x}, {y}"), "{e}");
        let e = Basemap::open("tiles/{z}/{x}/{y}.png", None)
            .unwrap_err()
            .to_string();
        assert!(e.contains("must start with http://"), "{e}");
    }

    #[test]
    fn bounds_are_four_degrees_in_order() {
        assert_eq!(
            parse_bounds("129.03, 35.07,129.05,35.09"),
            Some([129.03, 35.07, 129.05, 35.09])
        );
        assert_eq!(parse_bounds("1,2,3"), None);
        assert_eq!(parse_bounds("0,10,1,5"), None);
        assert_eq!(parse_bounds("0,a,1,5"), None);
    }

    #[test]
    fn formats_by_name_and_by_their_bytes() {
        assert_eq!(TileFormat::from_name("JPG"), Some(TileFormat::Jpeg));
        assert_eq!(TileFormat::from_name("pbf"), None);
        assert_eq!(
            TileFormat::sniff(b"\x89PNG\r\n\x1a\n...."),
            Some(TileFormat::Png)
        );
        assert_eq!(
            TileFormat::sniff(b"RIFF\0\0\0\0WEBPVP8 "),
            Some(TileFormat::Webp)
        );
        assert_eq!(TileFormat::sniff(b"\x1f\x8b"), None);
    }
}
