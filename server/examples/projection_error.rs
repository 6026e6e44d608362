//! Error of the GeoJSON projection (WGS84 local tangent plane at the mothership) against the point
//! at the true geodesic distance and azimuth (Vincenty), for points 1, 10 and 50 km away.
//!
//! `cargo run --release -p skimmer-server --example projection_error`

use skimmer_server::plan::geojson::projection_error_m;

fn main() {
    println!("latitude  max error at 1 km   10 km      50 km");
    for lat in [0.0, 35.0, 60.0, 80.0] {
        println!(
            "{lat:>7.0}°  {:>10.2} mm  {:>6.2} mm  {:>7.1} mm",
            1e3 * projection_error_m(lat, 1e3),
            1e3 * projection_error_m(lat, 1e4),
            1e3 * projection_error_m(lat, 5e4)
        );
    }
}
