//! Pictures of a run: the map with axes in metres and a scale bar, each robot in its own
//! colour with its id (first plan dashed, later plans dotted, what it drove solid, start,
//! goal and where it ended), obstacle tracks, the points where robots replanned, waited,
//! stopped or touched something, a legend wrapped into rows, and the outcome in the caption
//! (success, and each contact with where and when).
//!
//! SVG is written by hand; PNG rasterises the same SVG with `resvg`, its text set in the
//! DejaVu Sans subset shipped in `assets/fonts` (no system fonts needed). Any other file
//! extension is an error. Obstacle colours follow the paper's Figs. 5-6: stationary purple,
//! moving green.
use crate::sim::RunTrace;
use nomopp_planning::grid::OccupancyGrid;
use std::fmt::Write;
use std::path::Path;

/// The font of every text (PNG: loaded from this file, SVG viewers: by name).
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans-subset.ttf");
const FONT_FAMILY: &str = "DejaVu Sans";

/// Widest the legend and the caption grow, pixels.
const TEXT_WIDTH: f64 = 800.0;
const PAD: f64 = 8.0;
/// Room for the y tick labels, left of the map.
const AXIS_LEFT: f64 = 46.0;
/// Room for the x tick labels, below the map.
const AXIS_BOTTOM: f64 = 26.0;
const FONT_PX: f64 = 12.0;
const LINE: f64 = 18.0;

/// The outcome of the run drawn, for the caption.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Outcome {
    /// Whether every robot reached its goal without a contact.
    pub success: bool,
    /// Why not, when it did not.
    pub failure: Option<String>,
    /// Every contact (first contacts, as counted by ground truth).
    pub contacts: Vec<ContactNote>,
}

/// One contact.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactNote {
    /// The robot.
    pub robot: String,
    /// What it touched: `wall`, `obstacle o3`, `robot r2` (empty when unknown).
    pub with: String,
    /// Where, metres.
    pub x: f64,
    /// Where, metres.
    pub y: f64,
    /// Simulated time, seconds.
    pub t: f64,
}

impl Outcome {
    /// The outcome of run 0 from its report entry and its trace: contacts are the trace's
    /// `collision` events, matched in order with the report's list of what was touched.
    pub fn of_run(run: &crate::report::RunReport, trace: &RunTrace) -> Outcome {
        let mut contacts = Vec::new();
        for r in &trace.robots {
            let with: Vec<String> = run
                .robot_outcomes
                .iter()
                .find(|o| o.id == r.id)
                .map(|o| {
                    o.contacts
                        .iter()
                        .map(|c| match c {
                            crate::truth::Contact::Wall => "wall".to_string(),
                            crate::truth::Contact::Obstacle(id) => format!("obstacle {id}"),
                            crate::truth::Contact::Robot(id) => format!("robot {id}"),
                        })
                        .collect()
                })
                .unwrap_or_default();
            for (k, e) in r.events.iter().filter(|e| e.kind == "collision").enumerate() {
                contacts.push(ContactNote { robot: r.id.clone(), with: with.get(k).cloned().unwrap_or_default(), x: e.x, y: e.y, t: e.t });
            }
        }
        Outcome { success: run.success, failure: run.failure.clone(), contacts }
    }

    fn lines(&self) -> Vec<String> {
        let mut out = vec![match (self.success, &self.failure) {
            (true, _) => "Outcome: success, every robot reached its goal without a contact.".to_string(),
            (false, Some(f)) => format!("Outcome: failed ({f})."),
            (false, None) => "Outcome: failed.".to_string(),
        }];
        if !self.success || !self.contacts.is_empty() {
            out.push(match self.contacts.len() {
                0 => "No contact.".to_string(),
                n => {
                    let each: Vec<String> = self
                        .contacts
                        .iter()
                        .map(|c| {
                            let with = if c.with.is_empty() { String::new() } else { format!(" with {}", c.with) };
                            format!("{}{with} at ({:.1}, {:.1}) m, t = {:.1} s", c.robot, c.x, c.y, c.t)
                        })
                        .collect();
                    format!("{n} contact{}: {}.", if n == 1 { "" } else { "s" }, each.join("; "))
                }
            });
        }
        out
    }
}

/// Pixels per metre (capped so the map is at most 1600 px wide).
fn scale(grid: &OccupancyGrid) -> f64 {
    let w_m = grid.width() as f64 * grid.resolution();
    (1600.0 / w_m).min(16.0)
}

/// A generous estimate of a text's width in DejaVu Sans (wrapping errs on the short side).
fn text_width(s: &str, size: f64) -> f64 {
    s.chars().count() as f64 * size * 0.62
}

/// Splits `text` into lines no wider than `width`.
fn wrap(text: &str, size: f64, width: f64) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let candidate = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
        if text_width(&candidate, size) > width && !line.is_empty() {
            lines.push(std::mem::take(&mut line));
            line = word.to_string();
        } else {
            line = candidate;
        }
    }
    if !line.is_empty() {
        lines.push(line);
    }
    lines
}

/// The step of axis ticks: 1, 2 or 5 x 10^k metres, at least `min_px` apart.
fn tick_step(scale: f64, min_px: f64) -> f64 {
    let raw = min_px / scale;
    let mag = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0].iter().map(|k| k * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag)
}

fn fmt_m(v: f64, step: f64) -> String {
    let digits = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
    format!("{v:.digits$}")
}

/// The robots' colours, the view's palette (`nomopp_view::fleet::robot_color`), in trace order.
fn robot_colour(i: usize) -> String {
    nomopp_view::fleet::robot_color(i)
}

/// A legend entry: its symbol (SVG drawn in a 20 x 12 box whose top left is given) and its text.
struct Entry {
    symbol: Box<dyn Fn(f64, f64) -> String>,
    text: String,
}

fn entry(text: &str, symbol: impl Fn(f64, f64) -> String + 'static) -> Entry {
    Entry { symbol: Box::new(symbol), text: text.to_string() }
}

fn legend_entries(trace: &RunTrace) -> Vec<Entry> {
    let grey = "#555555";
    let mut e = vec![
        entry("first plan", move |x, y| format!(r#"<line x1="{x}" y1="{}" x2="{}" y2="{}" stroke="{grey}" stroke-width="2" stroke-dasharray="6,3"/>"#, y + 6.0, x + 20.0, y + 6.0)),
        entry("later plans", move |x, y| format!(r#"<line x1="{x}" y1="{}" x2="{}" y2="{}" stroke="{grey}" stroke-width="1.6" stroke-dasharray="2,2.5"/>"#, y + 6.0, x + 20.0, y + 6.0)),
        entry("driven", move |x, y| format!(r#"<line x1="{x}" y1="{}" x2="{}" y2="{}" stroke="{grey}" stroke-width="2.4"/>"#, y + 6.0, x + 20.0, y + 6.0)),
        entry("start, heading", move |x, y| {
            format!(
                r#"<circle cx="{}" cy="{}" r="5" fill="none" stroke="{grey}" stroke-width="2"/><line x1="{}" y1="{}" x2="{}" y2="{}" stroke="{grey}" stroke-width="2"/>"#,
                x + 7.0,
                y + 6.0,
                x + 7.0,
                y + 6.0,
                x + 17.0,
                y + 6.0
            )
        }),
        entry("goal", move |x, y| format!(r#"<rect x="{}" y="{}" width="10" height="10" fill="{grey}" stroke="black"/>"#, x + 5.0, y + 1.0)),
        entry("where it ended", move |x, y| format!(r#"<circle cx="{}" cy="{}" r="5.5" fill="{grey}" fill-opacity="0.7"/>"#, x + 10.0, y + 6.0)),
        entry("replan", |x, y| format!(r##"<circle cx="{}" cy="{}" r="5" fill="none" stroke="#ff7f0e" stroke-width="2.5"/>"##, x + 10.0, y + 6.0)),
        entry("wait", |x, y| format!(r##"<rect x="{}" y="{}" width="10" height="10" fill="none" stroke="#e6b800" stroke-width="2.5"/>"##, x + 5.0, y + 1.0)),
        entry("stop", |x, y| cross(x + 10.0, y + 6.0, 5.0, "#000000")),
        entry("refused Replan", |x, y| cross(x + 10.0, y + 6.0, 5.0, "#ff7f0e")),
        entry("contact", |x, y| format!(r##"<circle cx="{}" cy="{}" r="6" fill="none" stroke="#ff0000" stroke-width="3"/>"##, x + 10.0, y + 6.0)),
    ];
    if trace.robots.iter().any(|r| r.events.iter().any(|e| e.kind == "planner_lost")) {
        e.push(entry("planner lost", |x, y| cross(x + 10.0, y + 6.0, 5.0, "#7f7f7f")));
    }
    e.push(entry("stationary obstacle", |x, y| format!(r##"<circle cx="{}" cy="{}" r="5.5" fill="#8e44ad"/>"##, x + 10.0, y + 6.0)));
    e.push(entry("moving obstacle, track", |x, y| {
        format!(
            r##"<line x1="{x}" y1="{}" x2="{}" y2="{}" stroke="#2ca02c" stroke-width="1.5" stroke-opacity="0.5"/><circle cx="{}" cy="{}" r="5" fill="#2ca02c"/>"##,
            y + 6.0,
            x + 14.0,
            y + 6.0,
            x + 14.0,
            y + 6.0
        )
    }));
    for (i, r) in trace.robots.iter().enumerate() {
        let c = robot_colour(i);
        e.push(entry(&r.id, move |x, y| format!(r#"<rect x="{}" y="{}" width="14" height="10" rx="2" fill="{c}"/>"#, x + 3.0, y + 1.0)));
    }
    e
}

fn cross(x: f64, y: f64, m: f64, c: &str) -> String {
    format!(r#"<path d="M{:.2},{:.2} L{:.2},{:.2} M{:.2},{:.2} L{:.2},{:.2}" stroke="{c}" stroke-width="2.5"/>"#, x - m, y - m, x + m, y + m, x - m, y + m, x + m, y - m)
}

/// Lays the entries out in rows no wider than `width`; returns the SVG and the height used.
fn legend(entries: &[Entry], left: f64, top: f64, width: f64) -> (String, f64) {
    let mut out = String::new();
    let (mut x, mut y) = (left, top);
    for e in entries {
        let w = 24.0 + text_width(&e.text, FONT_PX) + 14.0;
        if x > left && x + w > left + width {
            x = left;
            y += LINE;
        }
        out += &(e.symbol)(x, y);
        let _ = writeln!(out, r#"<text x="{:.1}" y="{:.1}">{}</text>"#, x + 24.0, y + 10.5, xml_escape(&e.text));
        x += w;
    }
    (out, y + LINE - top)
}

/// The SVG text of a run on `grid`, titled `title`, without an outcome caption.
pub fn svg(grid: &OccupancyGrid, trace: &RunTrace, title: &str) -> String {
    picture(grid, trace, title, None)
}

/// The SVG text of a run on `grid`, titled `title`, with `outcome` in the caption.
pub fn picture(grid: &OccupancyGrid, trace: &RunTrace, title: &str, outcome: Option<&Outcome>) -> String {
    let s = scale(grid);
    let res = grid.resolution();
    let (ox, oy) = grid.origin();
    let (w_m, h_m) = (grid.width() as f64 * res, grid.height() as f64 * res);
    let (map_w, map_h) = (w_m * s, h_m * s);
    let wp = (AXIS_LEFT + map_w + PAD).max(360.0);
    let text_w = (wp - 2.0 * PAD).min(TEXT_WIDTH);

    // Header: the title, then the legend rows.
    let title_lines = wrap(title, 15.0, text_w);
    let mut head = String::new();
    let mut y = PAD;
    for l in &title_lines {
        let _ = writeln!(head, r#"<text x="{PAD}" y="{:.1}" font-size="15" font-weight="bold">{}</text>"#, y + 14.0, xml_escape(l));
        y += 20.0;
    }
    let (legend_svg, legend_h) = legend(&legend_entries(trace), PAD, y + 2.0, text_w);
    head += &legend_svg;
    let map_top = y + 2.0 + legend_h + 6.0;

    // Caption: the outcome and the scale bar.
    let caption: Vec<String> = outcome.map(|o| o.lines().iter().flat_map(|l| wrap(l, FONT_PX, text_w)).collect()).unwrap_or_default();
    let caption_top = map_top + map_h + AXIS_BOTTOM + 4.0;
    let hp = caption_top + LINE * (caption.len() as f64 + 1.0) + PAD;

    let px = |x: f64| AXIS_LEFT + (x - ox) * s;
    let py = |y: f64| map_top + (h_m - (y - oy)) * s;
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{wp:.0}" height="{hp:.0}" viewBox="0 0 {wp:.1} {hp:.1}" font-family="{FONT_FAMILY}, sans-serif" font-size="{FONT_PX}">"#
    );
    let _ = writeln!(out, r#"<rect x="0" y="0" width="{wp:.1}" height="{hp:.1}" fill="white"/>"#);
    out += &head;
    // Walls: one rectangle per horizontal run of blocked cells.
    let _ = writeln!(out, r##"<g fill="#333333" shape-rendering="crispEdges">"##);
    for cy in 0..grid.height() {
        let mut cx = 0;
        while cx < grid.width() {
            let blocked = |cx: usize| {
                let v = grid.value(cx, cy);
                !(0..50).contains(&v)
            };
            if blocked(cx) {
                let start = cx;
                while cx < grid.width() && blocked(cx) {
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
    let _ = writeln!(out, r##"<rect x="{:.2}" y="{map_top:.2}" width="{map_w:.2}" height="{map_h:.2}" fill="none" stroke="#888888"/>"##, AXIS_LEFT);

    // Axes in metres.
    let step = tick_step(s, 60.0);
    let mut v = (ox / step).ceil() * step;
    while v <= ox + w_m + 1e-9 {
        let x = px(v);
        let y0 = map_top + map_h;
        let _ = writeln!(
            out,
            r##"<line x1="{x:.2}" y1="{y0:.2}" x2="{x:.2}" y2="{:.2}" stroke="#444444"/><text x="{x:.2}" y="{:.2}" text-anchor="middle">{}</text>"##,
            y0 + 5.0,
            y0 + 18.0,
            fmt_m(v, step)
        );
        v += step;
    }
    let mut v = (oy / step).ceil() * step;
    while v <= oy + h_m + 1e-9 {
        let y = py(v);
        let _ = writeln!(
            out,
            r##"<line x1="{:.2}" y1="{y:.2}" x2="{AXIS_LEFT:.2}" y2="{y:.2}" stroke="#444444"/><text x="{:.2}" y="{:.2}" text-anchor="end">{}</text>"##,
            AXIS_LEFT - 5.0,
            AXIS_LEFT - 7.0,
            y + 4.0,
            fmt_m(v, step)
        );
        v += step;
    }
    let _ = writeln!(out, r#"<text x="{:.2}" y="{:.2}" text-anchor="end">x (m)</text>"#, AXIS_LEFT + map_w, map_top + map_h + AXIS_BOTTOM + 2.0);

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
    let mut labels = String::new();
    for (i, r) in trace.robots.iter().enumerate() {
        let c = robot_colour(i);
        for p in &r.later_paths {
            let _ = writeln!(
                out,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1.6" stroke-opacity="0.85" stroke-dasharray="2,2.5"/>"#,
                poly(&mut p.iter().map(|q| (q.x, q.y)))
            );
        }
        if r.global_path.len() > 1 {
            let _ = writeln!(
                out,
                r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="1.8" stroke-opacity="0.8" stroke-dasharray="6,3"/>"#,
                poly(&mut r.global_path.iter().map(|q| (q.x, q.y)))
            );
        }
        if r.travelled.len() > 1 {
            let _ = writeln!(out, r#"<polyline points="{}" fill="none" stroke="{c}" stroke-width="2.4"/>"#, poly(&mut r.travelled.iter().copied()));
        }
        if let Some(st) = r.start {
            let _ = writeln!(out, r#"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="none" stroke="{c}" stroke-width="2"/>"#, px(st.x), py(st.y), r.radius * s);
            let (hx, hy) = (st.x + 0.8 * st.theta.cos(), st.y + 0.8 * st.theta.sin());
            let _ = writeln!(out, r#"<line x1="{:.2}" y1="{:.2}" x2="{:.2}" y2="{:.2}" stroke="{c}" stroke-width="2"/>"#, px(st.x), py(st.y), px(hx), py(hy));
        }
        if let Some(g) = r.goal {
            let _ = writeln!(
                out,
                r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{c}" stroke="black"/>"#,
                px(g.x) - 0.3 * s,
                py(g.y) - 0.3 * s,
                0.6 * s,
                0.6 * s
            );
        }
        let end = r.travelled.last().copied().or(r.start.map(|p| (p.x, p.y)));
        if let Some((x, y)) = end {
            let _ = writeln!(out, r#"<circle cx="{:.2}" cy="{:.2}" r="{:.2}" fill="{c}" fill-opacity="0.7"/>"#, px(x), py(y), r.radius * s);
            let _ = writeln!(
                labels,
                r#"<text x="{:.2}" y="{:.2}" fill="{c}" font-weight="bold" stroke="white" stroke-width="3" paint-order="stroke">{}</text>"#,
                px(x) + r.radius * s + 2.0,
                py(y) - r.radius * s - 2.0,
                xml_escape(&r.id)
            );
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
                "stop" => out += &cross(x, y, m, "#000000"),
                "refused" => out += &cross(x, y, m, "#ff7f0e"),
                "planner_lost" => out += &cross(x, y, m, "#7f7f7f"),
                // Timing marks for deployment tests, at the planner_lost cross: not drawn.
                "halted" | "planner_back" => {}
                _ => {
                    let _ = writeln!(out, r##"<circle cx="{x:.2}" cy="{y:.2}" r="{:.2}" fill="none" stroke="#ff0000" stroke-width="3"/>"##, 1.5 * m);
                }
            }
        }
    }
    out += &labels;

    // Scale bar, then the outcome.
    let bar_m = tick_step(s, 80.0);
    let bar_y = caption_top + 6.0;
    let _ = writeln!(
        out,
        r##"<path d="M{PAD},{:.1} V{:.1} H{:.1} V{:.1}" fill="none" stroke="black" stroke-width="2"/><text x="{:.1}" y="{:.1}">{} m</text>"##,
        bar_y - 4.0,
        bar_y + 2.0,
        PAD + bar_m * s,
        bar_y - 4.0,
        PAD + bar_m * s + 6.0,
        bar_y + 4.0,
        fmt_m(bar_m, bar_m)
    );
    for (k, l) in caption.iter().enumerate() {
        let _ = writeln!(out, r#"<text x="{PAD}" y="{:.1}">{}</text>"#, caption_top + LINE * (k as f64 + 1.0) + 6.0, xml_escape(l));
    }
    out += "</svg>\n";
    out
}

fn xml_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// Why a picture could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The file name ends in neither `.svg` nor `.png`.
    #[error("{path}: a picture is .svg or .png, not {extension:?}")]
    Extension {
        /// The file.
        path: String,
        /// Its extension (empty: none).
        extension: String,
    },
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

/// The two formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Format {
    Svg,
    Png,
}

fn format_of(path: &Path) -> Result<Format, RenderError> {
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    match ext.as_str() {
        "svg" => Ok(Format::Svg),
        "png" => Ok(Format::Png),
        _ => Err(RenderError::Extension { path: path.display().to_string(), extension: ext }),
    }
}

/// Checks that `path` names a picture this module writes (`.svg` or `.png`), before a run.
///
/// # Errors
/// [`RenderError::Extension`].
pub fn check_path(path: &Path) -> Result<(), RenderError> {
    format_of(path).map(|_| ())
}

/// Rasterises an SVG text into PNG bytes, with the shipped font.
///
/// # Errors
/// A message when the SVG does not parse or the picture is empty.
pub fn png_bytes(svg_text: &str) -> Result<Vec<u8>, String> {
    let mut opt = resvg::usvg::Options { font_family: FONT_FAMILY.to_string(), ..resvg::usvg::Options::default() };
    let db = opt.fontdb_mut();
    db.load_font_data(FONT.to_vec());
    db.set_sans_serif_family(FONT_FAMILY);
    let tree = resvg::usvg::Tree::from_str(svg_text, &opt).map_err(|e| e.to_string())?;
    let size = tree.size().to_int_size();
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height()).ok_or_else(|| "empty picture".to_string())?;
    resvg::render(&tree, resvg::tiny_skia::Transform::default(), &mut pixmap.as_mut());
    pixmap.encode_png().map_err(|e| e.to_string())
}

/// Writes the picture: SVG for `.svg`, PNG for `.png` (any other extension is an error).
///
/// # Errors
/// [`RenderError`].
pub fn write(path: &Path, grid: &OccupancyGrid, trace: &RunTrace, title: &str, outcome: Option<&Outcome>) -> Result<(), RenderError> {
    let format = format_of(path)?;
    let text = picture(grid, trace, title, outcome);
    let name = path.display().to_string();
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RenderError::Io { path: name.clone(), source })?;
    }
    let bytes = match format {
        Format::Svg => text.into_bytes(),
        Format::Png => png_bytes(&text).map_err(|message| RenderError::Png { path: name.clone(), message })?,
    };
    std::fs::write(path, bytes).map_err(|source| RenderError::Io { path: name, source })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Event, RobotTrace};
    use nomopp_proto::msg::Pose;

    fn robot(id: &str, y: f64, events: Vec<Event>) -> RobotTrace {
        RobotTrace {
            id: id.into(),
            radius: 0.3,
            start: Some(Pose::new(0.5, y, 0.0)),
            goal: Some(Pose::new(3.5, y + 1.0, 0.0)),
            global_path: vec![Pose::new(0.5, y, 0.0), Pose::new(3.5, y + 1.0, 0.0)],
            later_paths: vec![],
            travelled: vec![(0.5, y), (2.0, y + 0.5)],
            events,
        }
    }

    fn trace() -> RunTrace {
        let robots = (0..12).map(|i| robot(&format!("robot-{i}"), 0.5 + 0.1 * i as f64, vec![])).collect::<Vec<_>>();
        let mut t = RunTrace { robots, obstacles: vec![] };
        t.robots[0].events.push(Event { x: 2.0, y: 1.5, t: 1.0, kind: "wait", wall_s: 0.0 });
        t.robots[1].events.push(Event { x: 2.2, y: 1.4, t: 4.25, kind: "collision", wall_s: 0.0 });
        t
    }

    fn grid() -> OccupancyGrid {
        let mut g = OccupancyGrid::free(40, 30, 0.1, (0.0, 0.0)).unwrap();
        g.set(10, 10, 100);
        g
    }

    /// Every `<text>` element's x and its estimated right end stay inside the picture.
    fn texts_fit(svg: &str) {
        let width: f64 = svg.split("width=\"").nth(1).and_then(|r| r.split('"').next()).and_then(|w| w.parse().ok()).unwrap();
        for part in svg.split("<text ").skip(1) {
            let x: f64 = part.split("x=\"").nth(1).and_then(|r| r.split('"').next()).and_then(|v| v.parse().ok()).unwrap();
            let body = part.split('>').nth(1).and_then(|r| r.split("</text").next()).unwrap();
            let anchor_end = part.split('>').next().unwrap().contains("text-anchor=\"end\"");
            let anchor_mid = part.split('>').next().unwrap().contains("text-anchor=\"middle\"");
            let size = if part.split('>').next().unwrap().contains("font-size=\"15\"") { 15.0 } else { FONT_PX };
            let w = text_width(&body.replace("&lt;", "<").replace("&gt;", ">").replace("&amp;", "&"), size);
            let right = if anchor_end { x } else if anchor_mid { x + w / 2.0 } else { x + w };
            assert!(right <= width + 1.0 || anchor_mid, "text {body:?} at x {x} overflows {width}");
        }
    }

    #[test]
    fn the_legend_wraps_inside_the_picture_and_each_robot_has_its_colour_and_label() {
        let g = grid();
        let t = trace();
        let outcome = Outcome {
            success: false,
            failure: Some("robot-1 touched robot-2".into()),
            contacts: vec![ContactNote { robot: "robot-1".into(), with: "robot robot-2".into(), x: 2.2, y: 1.4, t: 4.25 }],
        };
        let s = picture(&g, &t, "a long title that goes on and on <1>", Some(&outcome));
        assert!(s.starts_with("<svg") && s.contains("a long title that goes on and on &lt;1&gt;"));
        texts_fit(&s);
        for i in 0..12 {
            let c = robot_colour(i);
            assert!(s.contains(&format!("stroke=\"{c}\" stroke-width=\"2.4\"")), "robot {i} drives in {c}");
            assert!(s.contains(&format!(">robot-{i}</text>")), "robot {i} is labelled");
        }
        // The caption, wrapped into lines that fit.
        let text: Vec<&str> = s.split("<text ").skip(1).filter_map(|p| p.split('>').nth(1)?.split("</text").next()).collect();
        let text = text.join(" ");
        assert!(text.contains("Outcome: failed (robot-1 touched robot-2)."), "{text}");
        assert!(text.contains("1 contact: robot-1 with robot robot-2 at (2.2, 1.4) m, t = 4.2 s."), "{text}");
        assert!(s.contains(">x (m)</text>") && s.contains(" m</text>"), "axes and a scale bar");
    }

    #[test]
    fn svg_and_png_are_written_and_other_names_refused() {
        let g = grid();
        let t = trace();
        let dir = std::env::temp_dir().join(format!("sim-render-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = Outcome { success: true, ..Outcome::default() };
        write(&dir.join("a.svg"), &g, &t, "t", Some(&ok)).unwrap();
        write(&dir.join("a.PNG"), &g, &t, "t", Some(&ok)).unwrap();
        let png = std::fs::read(dir.join("a.PNG")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        for bad in ["a.jpg", "a", "a.svg.gz"] {
            let e = write(&dir.join(bad), &g, &t, "t", None).unwrap_err();
            assert!(matches!(e, RenderError::Extension { .. }), "{bad}: {e}");
            assert!(check_path(Path::new(bad)).is_err());
        }
        assert!(!dir.join("a.jpg").exists());
    }

    #[test]
    fn png_text_is_drawn_with_the_shipped_font() {
        let with = png_bytes(r#"<svg xmlns="http://www.w3.org/2000/svg" width="120" height="30"><rect width="120" height="30" fill="white"/><text x="4" y="20" font-family="sans-serif" font-size="16">Outcome</text></svg>"#).unwrap();
        let without = png_bytes(r#"<svg xmlns="http://www.w3.org/2000/svg" width="120" height="30"><rect width="120" height="30" fill="white"/></svg>"#).unwrap();
        let dark = |png: &[u8]| {
            let p = resvg::tiny_skia::Pixmap::decode_png(png).unwrap();
            p.pixels().iter().filter(|c| c.red() < 128).count()
        };
        assert_eq!(dark(&without), 0);
        assert!(dark(&with) > 40, "the text is rasterised: {} dark pixels", dark(&with));
    }

    #[test]
    fn ticks_are_round_metres() {
        assert_eq!(tick_step(16.0, 60.0), 5.0);
        assert_eq!(tick_step(100.0, 60.0), 1.0);
        assert_eq!(fmt_m(2.5, 0.5), "2.5");
        assert_eq!(fmt_m(10.0, 5.0), "10");
    }
}
