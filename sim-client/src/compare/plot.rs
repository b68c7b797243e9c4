//! Per-iteration line charts like the paper's Figs. 7-10, as self-contained SVG: one line
//! per method over the iterations (NO-MOPP blue, as in the paper), a hollow ring on each
//! failed iteration, and the paper's mean for each method as a dashed line of its colour.
//!
//! Path length is drawn for iterations with a path (gaps where none); execution time for
//! every iteration, on a log scale when the values span more than 30x (NO-MOPP's
//! milliseconds beside RRT\*'s seconds would otherwise sit on the axis).
use super::summary::{paper_figures, paper_names, ScenarioComparison};
use super::{Iteration, Method};

/// What a chart shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    /// Path length, metres (Figs. 7 and 9).
    PathLength,
    /// Execution time, seconds (Figs. 8 and 10).
    ExecutionTime,
}

const W: f64 = 900.0;
const H: f64 = 440.0;
const LEFT: f64 = 80.0;
const RIGHT: f64 = 20.0;
const TOP: f64 = 60.0;
const BOTTOM: f64 = 50.0;

fn colour(m: Method) -> &'static str {
    match m {
        Method::NoMopp => "#1f4fd6",
        Method::Rrt => "#d62728",
        Method::RrtStar => "#2a9d2a",
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// A y axis: linear or log10, mapping values to pixels.
struct Axis {
    lo: f64,
    hi: f64,
    log: bool,
}

impl Axis {
    fn fit(values: &[f64], log_if_span: Option<f64>) -> Axis {
        let finite: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        let (mut lo, mut hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| (a.min(*v), b.max(*v)));
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if let Some(span) = log_if_span {
            if lo > 0.0 && hi / lo > span {
                return Axis { lo: 10f64.powf(lo.log10().floor()), hi: 10f64.powf(hi.log10().ceil()), log: true };
            }
        }
        let pad = ((hi - lo) * 0.08).max(hi.abs() * 0.02).max(1e-6);
        Axis { lo: (lo - pad).max(0.0).min(lo), hi: hi + pad, log: false }
    }

    fn t(&self, v: f64) -> f64 {
        if self.log {
            (v.max(self.lo).log10() - self.lo.log10()) / (self.hi.log10() - self.lo.log10())
        } else {
            (v - self.lo) / (self.hi - self.lo)
        }
    }

    fn y(&self, v: f64) -> f64 {
        H - BOTTOM - self.t(v).clamp(0.0, 1.0) * (H - TOP - BOTTOM)
    }

    /// Labelled ticks: powers of ten on a log axis (written as 0.001, 0.01, 0.1, 1, 10, 100),
    /// 1, 2 or 5 x 10^k steps on a linear one, each with as many decimals as its step needs.
    fn ticks(&self) -> Vec<(f64, String)> {
        if self.log {
            let (a, b) = (self.lo.log10().round() as i32, self.hi.log10().round() as i32);
            return (a..=b).map(|e| (10f64.powi(e), decimals(10f64.powi(e), (-e).max(0) as usize))).collect();
        }
        let raw = (self.hi - self.lo) / 6.0;
        let mag = 10f64.powf(raw.log10().floor());
        let step = [1.0, 2.0, 5.0, 10.0].iter().map(|k| k * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
        let digits = if step >= 1.0 { 0 } else { (-step.log10().floor()) as usize };
        let mut v = (self.lo / step).ceil() * step;
        let mut out = Vec::new();
        while v <= self.hi + 1e-9 && out.len() < 20 {
            out.push((v, decimals(v, digits)));
            v += step;
        }
        out
    }

    /// Unlabelled minor ticks of a log axis: 2..9 x 10^k inside it.
    fn minor_ticks(&self) -> Vec<f64> {
        if !self.log {
            return Vec::new();
        }
        let (a, b) = (self.lo.log10().round() as i32, self.hi.log10().round() as i32);
        (a..b).flat_map(|e| (2..10).map(move |k| k as f64 * 10f64.powi(e))).collect()
    }
}

fn decimals(v: f64, digits: usize) -> String {
    let s = format!("{v:.digits$}");
    if s.starts_with('-') && s.trim_start_matches(['-', '0', '.']).is_empty() {
        s[1..].to_string()
    } else {
        s
    }
}

fn value(it: &Iteration, q: Quantity) -> Option<f64> {
    match q {
        Quantity::PathLength => it.reached_goal.then_some(it.path_length_m),
        Quantity::ExecutionTime => Some(it.execution_time_s),
    }
}

/// The chart of `q` over `sc`'s iterations.
pub fn svg(sc: &ScenarioComparison, q: Quantity) -> String {
    let (what, unit) = match q {
        Quantity::PathLength => ("path length", "m"),
        Quantity::ExecutionTime => ("execution time (global + replanning)", "s"),
    };
    let fig = paper_names(&sc.scenario).map(|(_, l, t)| if q == Quantity::PathLength { l } else { t });
    let n = sc.iterations.iter().map(|i| i.iteration + 1).max().unwrap_or(1) as f64;
    let paper = |m: Method| {
        paper_figures(&sc.scenario, m).map(|p| if q == Quantity::PathLength { p.path_length_mean_m } else { p.execution_time_mean_s })
    };
    let mut all: Vec<f64> = sc.iterations.iter().filter_map(|i| value(i, q)).collect();
    all.extend(Method::ALL.iter().filter_map(|m| paper(*m)));
    let axis = Axis::fit(&all, (q == Quantity::ExecutionTime).then_some(30.0));
    let x = |i: f64| LEFT + if n > 1.0 { (i - 1.0) / (n - 1.0) } else { 0.5 } * (W - LEFT - RIGHT);

    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"{H}\" viewBox=\"0 0 {W} {H}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"{W}\" height=\"{H}\" fill=\"white\"/>\n"
    );
    let title = format!(
        "{}{} per iteration, {}{}",
        fig.map(|f| format!("{f} (nomopp): ")).unwrap_or_default(),
        what,
        sc.scenario,
        if axis.log { " (log scale)" } else { "" }
    );
    s += &format!("<text x=\"{LEFT}\" y=\"22\" font-size=\"15\">{}</text>\n", esc(&title));
    // Axes and grid.
    for t in axis.minor_ticks() {
        let y = axis.y(t);
        s += &format!(
            "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#f3f3f3\"/><line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{LEFT}\" y2=\"{y:.1}\" stroke=\"#444\"/>\n",
            W - RIGHT,
            LEFT - 3.0
        );
    }
    for (t, label) in axis.ticks() {
        let y = axis.y(t);
        s += &format!(
            "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#e4e4e4\"/><line x1=\"{:.1}\" y1=\"{y:.1}\" x2=\"{LEFT}\" y2=\"{y:.1}\" stroke=\"#444\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\">{}</text>\n",
            W - RIGHT,
            LEFT - 6.0,
            LEFT - 8.0,
            y + 4.0,
            label
        );
    }
    s += &format!(
        "<rect x=\"{LEFT}\" y=\"{TOP}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"#444\"/>\n",
        W - LEFT - RIGHT,
        H - TOP - BOTTOM
    );
    let xstep = if n <= 10.0 { 1.0 } else { (n / 10.0).ceil() };
    let mut i = 1.0;
    while i <= n {
        s += &format!("<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">{}</text>\n", x(i), H - BOTTOM + 16.0, i as u64);
        i += xstep;
    }
    s += &format!("<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\">iteration</text>\n", (LEFT + W - RIGHT) / 2.0, H - 12.0);
    s += &format!(
        "<text x=\"18\" y=\"{:.1}\" text-anchor=\"middle\" transform=\"rotate(-90 18 {:.1})\">{} ({unit})</text>\n",
        (TOP + H - BOTTOM) / 2.0,
        (TOP + H - BOTTOM) / 2.0,
        esc(what)
    );
    // Legend.
    let mut lx = LEFT;
    for m in Method::ALL {
        let c = colour(m);
        s += &format!(
            "<line x1=\"{lx}\" y1=\"42\" x2=\"{:.1}\" y2=\"42\" stroke=\"{c}\" stroke-width=\"2\"/><text x=\"{:.1}\" y=\"46\">{}</text>\n",
            lx + 22.0,
            lx + 27.0,
            esc(m.label())
        );
        lx += 95.0;
    }
    s += &format!(
        "<line x1=\"{lx}\" y1=\"42\" x2=\"{:.1}\" y2=\"42\" stroke=\"#666\" stroke-dasharray=\"6 4\"/><text x=\"{:.1}\" y=\"46\">paper's mean</text>\n",
        lx + 22.0,
        lx + 27.0
    );
    lx += 120.0;
    s += &format!(
        "<circle cx=\"{:.1}\" cy=\"42\" r=\"3.5\" fill=\"white\" stroke=\"#666\"/><text x=\"{:.1}\" y=\"46\">failed iteration</text>\n",
        lx + 8.0,
        lx + 16.0
    );
    // Paper means, then our lines.
    for m in Method::ALL {
        if let Some(v) = paper(m) {
            let y = axis.y(v);
            s += &format!(
                "<line x1=\"{LEFT}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-dasharray=\"6 4\" stroke-width=\"1.2\"/>\n",
                W - RIGHT,
                colour(m)
            );
        }
    }
    for m in Method::ALL {
        let c = colour(m);
        let mut its: Vec<&Iteration> = sc.iterations.iter().filter(|i| i.method == m).collect();
        its.sort_by_key(|i| i.iteration);
        let mut run: Vec<String> = Vec::new();
        let flush = |run: &mut Vec<String>, s: &mut String| {
            if run.len() == 1 {
                *s += &format!("<circle cx=\"{}\" r=\"2\" fill=\"{c}\"/>\n", run[0].replace(',', "\" cy=\""));
            } else if run.len() > 1 {
                *s += &format!("<polyline fill=\"none\" stroke=\"{c}\" stroke-width=\"1.6\" points=\"{}\"/>\n", run.join(" "));
            }
            run.clear();
        };
        for it in &its {
            match value(it, q) {
                Some(v) => run.push(format!("{:.1},{:.1}", x(it.iteration as f64 + 1.0), axis.y(v))),
                None => flush(&mut run, &mut s),
            }
        }
        flush(&mut run, &mut s);
        for it in its.iter().filter(|i| !i.success) {
            let y = value(it, q).map(|v| axis.y(v)).unwrap_or(H - BOTTOM);
            s += &format!(
                "<circle cx=\"{:.1}\" cy=\"{y:.1}\" r=\"3.5\" fill=\"white\" stroke=\"{c}\" stroke-width=\"1.4\"/>\n",
                x(it.iteration as f64 + 1.0)
            );
        }
    }
    s += "</svg>\n";
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nomopp_proto::msg::Pose;

    fn it(method: Method, i: u32, len: f64, t: f64, ok: bool) -> Iteration {
        Iteration {
            scenario: "complex-maze".into(),
            method,
            iteration: i,
            seed: i as u64,
            start: Pose::new(0.0, 0.0, 0.0),
            direct_distance_m: 50.0,
            reached_goal: ok,
            success: ok,
            path_length_m: if ok { len } else { 0.0 },
            global_path_length_m: len,
            execution_time_s: t,
            global_planning_time_s: t,
            replanning_time_s: 0.0,
            drive_time_s: None,
            collisions: 0,
            replans: 0.0,
            waits: 0.0,
            failure: None,
        }
    }

    #[test]
    fn a_chart_has_a_line_per_method_and_rings_on_failures() {
        let mut its = Vec::new();
        for i in 0..4 {
            its.push(it(Method::NoMopp, i, 65.0 + i as f64, 0.01, true));
            its.push(it(Method::Rrt, i, 90.0, 0.05, i != 2));
            its.push(it(Method::RrtStar, i, 80.0, 1.0, true));
        }
        let sc = ScenarioComparison::new("complex-maze", its);
        let len = svg(&sc, Quantity::PathLength);
        assert!(len.starts_with("<svg") && len.contains("Fig. 7"));
        // RRT's line breaks at its failed iteration 2: two pieces (a polyline and a dot).
        assert_eq!(len.matches("<polyline").count(), 3, "{len}");
        assert_eq!(len.matches("r=\"2\" fill=\"#d62728\"").count(), 1, "{len}");
        assert_eq!(len.matches("r=\"3.5\" fill=\"white\" stroke=\"#d62728\"").count(), 1);
        let time = svg(&sc, Quantity::ExecutionTime);
        assert!(time.contains("Fig. 8") && time.contains("log scale"));
        // Real decades on the log axis, not rounded-away labels.
        for label in [">0.01<", ">0.1<", ">1<"] {
            assert!(time.contains(label), "{label} in {time}");
        }
    }

    #[test]
    fn log_ticks_are_decades_written_in_full() {
        let axis = Axis::fit(&[0.00042, 3.5, 120.0], Some(30.0));
        assert!(axis.log);
        let labels: Vec<String> = axis.ticks().into_iter().map(|(_, l)| l).collect();
        assert_eq!(labels, ["0.0001", "0.001", "0.01", "0.1", "1", "10", "100", "1000"]);
        assert_eq!(axis.minor_ticks().len(), 7 * 8);
        let lin = Axis::fit(&[60.0, 70.0], None);
        let labels: Vec<String> = lin.ticks().into_iter().map(|(_, l)| l).collect();
        assert!(labels.iter().all(|l| !l.contains('.')), "{labels:?}");
    }
}
