//! `/basemap` and `/tiles/{z}/{x}/{y}`: the chart the dashboard draws under the fleet for
//! missions in WGS 84 (`mothership --tiles`; none by default).

use axum::Json;
use axum::extract::{Path, State};
use axum::http::header::{CACHE_CONTROL, CONTENT_TYPE};
use axum::response::IntoResponse;
use serde::Serialize;

use super::AppState;
use super::error::{ApiError, ErrorBody};
use crate::basemap::{MAX_ZOOM, Source};

/// How long a browser may keep a tile served from the MBTiles file (the file does not change
/// while the mothership runs).
pub const TILE_CACHE_CONTROL: &str = "public, max-age=3600";

/// A tile's bytes as they are (the OpenAPI form of the tile route's answer).
#[derive(Debug)]
pub struct TileImage;

impl utoipa::PartialSchema for TileImage {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{KnownFormat, ObjectBuilder, SchemaFormat, Type};
        ObjectBuilder::new()
            .schema_type(Type::String)
            .format(Some(SchemaFormat::KnownFormat(KnownFormat::Binary)))
            .description(Some("the image file, as stored"))
            .into()
    }
}

impl utoipa::ToSchema for TileImage {}

/// Where the source is.
#[derive(Debug, Clone, Copy, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum BasemapSource {
    /// an XYZ URL template: the browser fetches the tiles from there
    Xyz,
    /// an MBTiles file served by this mothership at `/api/v1/tiles/{z}/{x}/{y}`
    Mbtiles,
}

/// The basemap the dashboard draws under missions planned in WGS 84 (their `geo_origin`).
/// Without `--tiles` every field is `null`: no basemap (the dashboard draws its grid only).
#[derive(Debug, Clone, Serialize, utoipa::ToSchema)]
pub struct BasemapView {
    /// the tile URL template with `{z}`, `{x}` and `{y}` (web-mercator XYZ numbering, y from the
    /// north): `/api/v1/tiles/{z}/{x}/{y}` for an MBTiles file, else the operator's template;
    /// `null`: no basemap configured
    pub tiles: Option<String>,
    /// `xyz` or `mbtiles`; `null` without a basemap
    pub source: Option<BasemapSource>,
    /// lowest zoom level with tiles
    #[schema(minimum = 0, maximum = 24)]
    pub min_zoom: Option<u8>,
    /// highest zoom level with tiles
    #[schema(minimum = 0, maximum = 24)]
    pub max_zoom: Option<u8>,
    /// the text to show with the tiles (their licence), if any
    pub attribution: Option<String>,
    /// the area with tiles, `[west, south, east, north]` [deg], if known
    #[schema(value_type = Option<Vec<f64>>, min_items = 4, max_items = 4)]
    pub bounds: Option<[f64; 4]>,
}

/// The basemap's configuration: a tile URL template, its zoom range, attribution and bounds; or,
/// without `--tiles`, every field `null`.
#[utoipa::path(get, path = "/api/v1/basemap", tag = "basemap",
    responses((status = 200, description = "the basemap, or every field null: none configured", body = BasemapView)))]
pub async fn config(State(state): State<AppState>) -> Json<BasemapView> {
    Json(match state.basemap.as_deref() {
        None => BasemapView {
            tiles: None,
            source: None,
            min_zoom: None,
            max_zoom: None,
            attribution: None,
            bounds: None,
        },
        Some(b) => BasemapView {
            tiles: Some(b.tiles_url().to_string()),
            source: Some(match b.source {
                Source::Xyz { .. } => BasemapSource::Xyz,
                Source::MbTiles { .. } => BasemapSource::Mbtiles,
            }),
            min_zoom: Some(b.min_zoom),
            max_zoom: Some(b.max_zoom),
            attribution: b.attribution.clone(),
            bounds: b.bounds,
        },
    })
}

/// An image tile of the MBTiles file (`--tiles FILE`), web-mercator XYZ numbering (y from the
/// north; the file's TMS rows are flipped). A tile the file does not have, coordinates outside
/// zoom `z`'s grid (`x`, `y` < 2^z) or malformed, and every tile when the basemap is not a file
/// (none, or an XYZ template the browser fetches itself), are a 404.
#[utoipa::path(get, path = "/api/v1/tiles/{z}/{x}/{y}", tag = "basemap",
    params(
        ("z" = u8, Path, minimum = 0, maximum = 24, description = "zoom level"),
        ("x" = u32, Path, minimum = 0, maximum = 16_777_215, description = "column, from the west (< 2^z)"),
        ("y" = u32, Path, minimum = 0, maximum = 16_777_215, description = "row, from the north (< 2^z)")),
    responses(
        (status = 200, description = "the tile (cacheable for an hour)",
            content((TileImage = "image/png"), (TileImage = "image/jpeg"), (TileImage = "image/webp")),
            headers(("Cache-Control" = String, description = "public, max-age=3600"))),
        (status = 404, description = "no such tile, or no MBTiles file configured", body = ErrorBody)))]
pub async fn tile(
    State(state): State<AppState>,
    path: Result<Path<(String, String, String)>, axum::extract::rejection::PathRejection>,
) -> Result<impl IntoResponse, ApiError> {
    let Ok(Path((z, x, y))) = path else {
        return Err(ApiError::not_found("no such tile (malformed)"));
    };
    let (Ok(z), Ok(x), Ok(y)) = (z.parse::<u8>(), x.parse::<u64>(), y.parse::<u64>()) else {
        return Err(ApiError::not_found(
            "no such tile: z, x and y are integers ≥ 0",
        ));
    };
    if z > MAX_ZOOM {
        return Err(ApiError::not_found(format!(
            "no such tile: zoom levels are 0..={MAX_ZOOM}"
        )));
    }
    if x >= 1 << z || y >= 1 << z {
        return Err(ApiError::not_found(format!(
            "no such tile: zoom {z} has x and y below {}",
            1u64 << z
        )));
    }
    let Some(b) = state
        .basemap
        .clone()
        .filter(|b| matches!(b.source, Source::MbTiles { .. }))
    else {
        return Err(ApiError::not_found(
            "no tiles here: the mothership serves tiles only with --tiles FILE.mbtiles",
        ));
    };
    let found = tokio::task::spawn_blocking(move || b.tile(z, x, y))
        .await?
        .map_err(ApiError::internal)?;
    let Some(t) = found else {
        return Err(ApiError::not_found(format!(
            "the basemap has no tile {z}/{x}/{y}"
        )));
    };
    Ok((
        [(CONTENT_TYPE, t.mime), (CACHE_CONTROL, TILE_CACHE_CONTROL)],
        t.data,
    ))
}
