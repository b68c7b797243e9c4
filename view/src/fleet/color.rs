//! The colour of each robot on the page: a fixed palette for the first robots, then
//! golden-angle hues.

/// Colours of the first robots, then golden-angle hues.
const PALETTE: [&str; 12] =
    ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf", "#e377c2", "#8c564b", "#bcbd22", "#3949ab", "#00897b", "#c2185b"];

/// The colour of the `n`-th robot seen (0-based).
pub fn robot_color(n: usize) -> String {
    if let Some(c) = PALETTE.get(n) {
        return (*c).to_string();
    }
    let hue = (n as f64 * 137.508) % 360.0;
    let (r, g, b) = hsl_to_rgb(hue, 0.65, 0.42);
    format!("#{r:02x}{g:02x}{b:02x}")
}

fn hsl_to_rgb(h: f64, s: f64, l: f64) -> (u8, u8, u8) {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let x = c * (1.0 - ((h / 60.0) % 2.0 - 1.0).abs());
    let m = l - c / 2.0;
    let (r, g, b) = match (h / 60.0) as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let to = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    (to(r), to(g), to(b))
}
