//! Exports of a plan: per-drone CSV (time, position, colour) for show tools and LED
//! controllers, and the show on the map — KML (Google Earth) and GeoJSON — placed at a
//! geographic origin ([`crate::geodetic::Origin`]).

use aeroswarm_plan::Plan;

use crate::geodetic::Origin;

/// A mixed fleet's `types.csv`, written beside per-drone files so a show tool or a launch
/// script knows which airframe flies which file: `drone,type,ground,body_radius_m,
/// separation_m,separation_vertical_m,max_speed_horizontal_mps,max_speed_vertical_mps,
/// max_accel_mps2`.
pub fn types_csv(v: &aeroswarm_plan::fleet::Vehicles) -> String {
    let mut out = String::from(
        "drone,type,ground,body_radius_m,separation_m,separation_vertical_m,\
         max_speed_horizontal_mps,max_speed_vertical_mps,max_accel_mps2\n",
    );
    for d in 0..v.of_drone.len() {
        let t = v.type_of(d);
        out.push_str(&format!(
            "{d},{},{},{},{},{},{},{},{}\n",
            t.name,
            t.ground,
            t.body_radius_m,
            t.separation.horizontal_m,
            t.separation.vertical_m,
            t.max_speed_horizontal_mps,
            t.max_speed_vertical_mps,
            t.max_accel_mps2
        ));
    }
    out
}

/// Drone `d`'s CSV at `rate_hz`: `t,x,y,z,r,g,b` (s, m ENU, 0–255), colours from `color(d, t)`,
/// and `yaw_deg` (ENU: 0 east, counter-clockwise, unwrapped) when the plan has headings.
pub fn drone_csv(
    plan: &Plan,
    d: usize,
    rate_hz: f64,
    color: &dyn Fn(usize, f64) -> [u8; 3],
) -> String {
    let track = plan.yaw.get(d);
    let mut out = String::from(if track.is_some() {
        "t,x,y,z,r,g,b,yaw_deg\n"
    } else {
        "t,x,y,z,r,g,b\n"
    });
    for t in plan.sample_times(rate_hz) {
        let p = plan.sample(d, t).position;
        let [r, g, b] = color(d, t);
        out.push_str(&format!(
            "{t:.3},{:.4},{:.4},{:.4},{r},{g},{b}",
            p.x, p.y, p.z
        ));
        if let Some(track) = track {
            let yaw = aeroswarm_plan::yaw::sample(track, t).0;
            out.push_str(&format!(",{:.3}", yaw.to_degrees()));
        }
        out.push('\n');
    }
    out
}

/// Every drone's path on the Earth, sampled at `rate_hz`: `(lon°, lat°, alt m)` per sample.
pub fn geodetic_paths(plan: &Plan, origin: &Origin, rate_hz: f64) -> Vec<Vec<[f64; 3]>> {
    let times = plan.sample_times(rate_hz);
    (0..plan.segments.len())
        .map(|d| {
            times
                .iter()
                .map(|&t| {
                    let g = origin.to_geodetic(plan.sample(d, t).position);
                    [g.lon_deg, g.lat_deg, g.alt_m]
                })
                .collect()
        })
        .collect()
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// KML: one placemark per drone with its path as an absolute-altitude line string.
pub fn kml(name: &str, paths: &[Vec<[f64; 3]>]) -> String {
    let mut out = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<kml xmlns=\"http://www.opengis.net/kml/2.2\">\n<Document>\n<name>{}</name>\n",
        xml_escape(name)
    );
    for (d, path) in paths.iter().enumerate() {
        out.push_str(&format!(
            "<Placemark><name>drone {d}</name><LineString><altitudeMode>absolute</altitudeMode><coordinates>\n"
        ));
        for p in path {
            out.push_str(&format!("{:.9},{:.9},{:.3}\n", p[0], p[1], p[2]));
        }
        out.push_str("</coordinates></LineString></Placemark>\n");
    }
    out.push_str("</Document>\n</kml>\n");
    out
}

/// GeoJSON: a feature collection with one line string (`[lon, lat, alt]`) per drone.
pub fn geojson(name: &str, paths: &[Vec<[f64; 3]>]) -> serde_json::Value {
    serde_json::json!({
        "type": "FeatureCollection",
        "name": name,
        "features": paths.iter().enumerate().map(|(d, p)| serde_json::json!({
            "type": "Feature",
            "properties": { "drone": d },
            "geometry": { "type": "LineString", "coordinates": p },
        })).collect::<Vec<_>>(),
    })
}
