//! Pictures of a run: the map, each robot's global path, the paths it adopted later, what it
//! actually drove, obstacle tracks, and the points where it replanned, waited, stopped or
//! collided. SVG written by hand; PNG by rasterising that SVG with `resvg` (without fonts,
//! so the PNG has no legend text).
//!
//! Colours follow the paper's Figs. 5-6: stationary obstacles purple, moving ones green.
use crate::sim::RunTrace;
use nomopp_planning::grid::OccupancyGrid;
use std::fmt::Write;
use std::path::Path;

/// Pixels per metre (capped so the picture is at most 1600 px wide).
fn scale(grid: &OccupancyGrid) -> f64 {
    let w_m = grid.width() as f64 * grid.resolution();
    (1600.0 / w_m).min(16.0)
}

/// The SVG text of a run on `grid`, titled `title`.
pub fn svg(grid: &OccupancyGrid, trace: &RunTrace, title: &str) -> String {
    let s = scale(grid);
    let res = grid.resolution();
    let (ox, oy) = grid.origin();
    let (w_m, h_m) = (grid.width() as f64 * res, grid.height() as f64 * res);
    let legend_h = 28.0;
    let (wp, hp) = (w_m * s, h_m * s + legend_h);
    let px = |x: f64| (x - ox) * s;
    let py = |y: f64| (h_m - (y - oy)) * s + legend_h;
    let mut out = String::new();
    let _ = writeln!(out, r#"<svg xmlns="http://www.w3.org/2000/svg" width="{wp:.0}" height="{hp:.0}" viewBox="0 0 {wp:.1} {hp:.1}">"#);
    let _ = writeln!(out, r#"<rect x="0" y="0" width="{wp:.1}" height="{hp:.1}" fill="white"/>"#);
    // Walls: one rectangle per horizontal run of blocked cells.
    let _ = writeln!(out, r##"<g fill="#333333" shape-rendering="crispEdges">"##);
    for cy in 0..grid.height() {
        let mut cx = 0;
        while cx < grid.width() {
            let v = grid.value(cx, cy);
            if v >= 50 || v < 0 {
                let start = cx;
                while cx < grid.width() && {
                    let v = grid.value(cx, cy);
                    v >= 50 || v < 0
                } {
                    cx += 1;
                }
                let x = px(ox + start as f64 * res);
                let y = py(oy + (cy + 1) as f64 * res);
                let _ = writeln!(out, r#"<rect x="{x:.2}" y="{y:.2}" width="{:.2}" height="{:.2}"/>"#, (cx - start) as f64 * res * s, res * s);
            } else {
                cx += 1;
            }
        }
    }
    let _ = writeln!(out, "</g>");
    let poly = |pts: &mut dyn Iterator<Item = (f64, f64)>| -> String {
        pts.map(|(x, y)| format!("{:.2},{:.2}", px(x), py(y))).collect::<Vec<_>>().join(" ")
    };
    // Obstacle tracks and final positions.
    for o in &trace.obstacles {
        let colour = if o.moving { "#2ca02c" } else { "#8e44ad" };
        if o.moving && o.track.len() > 1 {
            let _ = writeln!(
                out,
                r#"<polyline points="{}" fill="none" stroke="{colour}" stroke-width="1.5" stroke-opacity="0.5"/>"#,
                poly(&mut o.track.iter().copied())
            );
        }
        if let Some(&(x, y)) = o.track.last() {
            let _ = writeln!(out, r#"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="{colour}"/>"#, px(x), py(y), o.radius * s);
        }
    }
    for r in &trace.robots {
        for p in &r.later_paths {
            let _ = writeln!(
                out,
                r##"<polyline points="{}" fill="none" stroke="#ff7f0e" stroke-width="1.5" stroke-opacity="0.8"/>"##,
                poly(&mut p.iter().map(|q| (q.x, q.y)))
            );
        }
        if r.global_path.len() > 1 {
            let _ = writeln!(
                out,
                r##"<polyline points="{}" fill="none" stroke="#1f77b4" stroke-width="2" stroke-dasharray="6,4"/>"##,
                poly(&mut r.global_path.iter().map(|q| (q.x, q.y)))
            );
        }
        if r.travelled.len() > 1 {
            let _ = writeln!(
                out,
                r##"<polyline points="{}" fill="none" stroke="#d62728" stroke-width="2"/>"##,
                poly(&mut r.travelled.iter().copied())
            );
        }
        if let Some(st) = r.start {
            let _ = writeln!(out, r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="none" stroke="#1f77b4" stroke-width="2"/>"##, px(st.x), py(st.y), r.radius * s);
            let (hx, hy) = (st.x + 0.8 * st.theta.cos(), st.y + 0.8 * st.theta.sin());
            let _ = writeln!(out, r##"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="#1f77b4" stroke-width="2"/>"##, px(st.x), py(st.y), px(hx), py(hy));
        }
        if let Some(g) = r.goal {
            let _ = writeln!(out, r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="#ffd700" stroke="black"/>"##, px(g.x) - 0.3 * s, py(g.y) - 0.3 * s, 0.6 * s, 0.6 * s);
        }
        if let Some(&(x, y)) = r.travelled.last() {
            let _ = writeln!(out, r##"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="#d62728" fill-opacity="0.6"/>"##, px(x), py(y), r.radius * s);
        }
        for e in &r.events {
            let (x, y) = (px(e.x), py(e.y));
            let m = 0.35 * s;
            match e.kind {
                "replan" => {
                    let _ = writeln!(out, r##"<circle cx="{x:.2}" cy="{y:.2}" r="{m:.2}" fill="none" stroke="#ff7f0e" stroke-width="2.5"/>"##);
                }
                "wait" => {
                    let _ = writeln!(out, r##"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="none" stroke="#e6b800" stroke-width="2.5"/>"##, x - m, y - m, 2.0 * m, 2.0 * m);
                }
                "stop" | "planner_lost" | "refused" => {
                    let c = match e.kind {
                        "stop" => "#000000",
                        "refused" => "#ff7f0e",
                        _ => "#7f7f7f",
                    };
                    let _ = writeln!(out, r#"<path d="M{:.2},{:.2} L{:.2},{:.2} M{:.2},{:.2} L{:.2},{:.2}" stroke="{c}" stroke-width="2.5"/>"#, x - m, y - m, x + m, y + m, x - m, y + m, x + m, y - m);
                }
                // Timing marks for deployment tests, at the planner_lost cross: not drawn.
                "halted" | "planner_back" => {}
                _ => {
                    let _ = writeln!(out, r##"<circle cx="{x:.2}" cy="{y:.2}" r="{:.2}" fill="none" stroke="#ff0000" stroke-width="3"/>"##, 1.5 * m);
                }
            }
        }
    }
    let _ = writeln!(
        out,
        r##"<text x="6" y="18" font-family="sans-serif" font-size="14">{} &#8212; blue dashed: global path; orange: replanned paths (circle: replan, square: wait, cross: stop, orange cross: refused replan); red: travelled; purple/green: stationary/moving obstacles</text>"##,
        xml_escape(title)
    );
    out += "</svg>\n";
    out
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// Writing the file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Rasterising failed.
    #[error("{path}: {message}")]
    Png {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
}

/// Writes the picture: SVG, or PNG when the name ends in `.png`.
///
/// # Errors
/// [`RenderError`].
pub fn write(path: &Path, grid: &OccupancyGrid, trace: &RunTrace, title: &str) -> Result<(), RenderError> {
    let text = svg(grid, trace, title);
    let name = path.display().to_string();
    let is_png = path.extension().and_then(|e| e.to_str()).map(|e| e.eq_ignore_ascii_case("png")).unwrap_or(false);
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RenderError::Io { path: name.clone(), source })?;
    }
    if !is_png {
        return std::fs::write(path, text).map_err(|source| RenderError::Io { path: name, source });
    }
    let png = |m: String| RenderError::Png { path: name.clone(), message: m };
    let tree = resvg::usvg::Tree::from_str(&text, &resvg::usvg::Options::default()).map_err(|e| png(e.to_string()))?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| png("empty picture".into()))?;
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.save_png(path).map_err(|e| png(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Event, RobotTrace};
    use nomopp_proto::msg::Pose;

    #[test]
    fn svg_and_png_are_written() {
        let mut g = OccupancyGrid::free(40, 30, 0.1, (0.0, 0.0)).unwrap();
        g.set(10, 10, 100);
        let trace = RunTrace {
            robots: vec![RobotTrace {
                id: "r1".into(),
                radius: 0.3,
                start: Some(Pose::new(0.5, 0.5, 0.0)),
                goal: Some(Pose::new(3.5, 2.5, 0.0)),
                global_path: vec![Pose::new(0.5, 0.5, 0.0), Pose::new(3.5, 2.5, 0.0)],
                later_paths: vec![],
                travelled: vec![(0.5, 0.5), (2.0, 1.5)],
                events: vec![Event { x: 2.0, y: 1.5, t: 1.0, kind: "wait", wall_s: 0.0 }],
            }],
            obstacles: vec![],
        };
        let s = svg(&g, &trace, "t<1>");
        assert!(s.starts_with("<svg") && s.contains("polyline") && s.contains("t&lt;1&gt;"));
        let dir = std::env::temp_dir().join(format!("sim-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write(&dir.join("a.svg"), &g, &trace, "t").unwrap();
        write(&dir.join("a.png"), &g, &trace, "t").unwrap();
        let png = std::fs::read(dir.join("a.png")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }
}
