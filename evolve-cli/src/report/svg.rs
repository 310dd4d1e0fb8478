//! Inline SVG figures: line charts with axes and legends, horizontal bar
//! rows, and top-down pictures of recorded episodes. Every number is
//! written with fixed precision, so a run always gives the same page.

use super::markup::esc;
use corral_core::{Obstacle, Scenario, Vec2};
use corral_trainer::record::EpisodeLog;
use std::fmt::Write;

/// Colours of series, cycled.
pub const PALETTE: [&str; 8] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf",
];

/// One line of a chart.
pub struct Series {
    /// Legend text.
    pub name: String,
    /// CSS colour.
    pub color: String,
    /// Points, in data units.
    pub points: Vec<(f64, f64)>,
    /// Dots at every point.
    pub markers: bool,
}

/// A horizontal reference line.
pub struct Rule {
    /// Where, in data units.
    pub y: f64,
    /// Its label.
    pub label: String,
}

/// A line chart's frame.
pub struct Chart<'a> {
    /// The `aria-label` and heading inside the figure.
    pub title: &'a str,
    /// Under the x axis.
    pub x_label: &'a str,
    /// Beside the y axis.
    pub y_label: &'a str,
    /// Logarithmic y axis (non-positive values are left out).
    pub log_y: bool,
}

const W: f64 = 640.0;
const H: f64 = 300.0;
const LEFT: f64 = 64.0;
const RIGHT: f64 = 170.0;
const TOP: f64 = 16.0;
const BOTTOM: f64 = 44.0;

/// Round tick values covering `[lo, hi]`.
fn ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let mag = 10f64.powf((span / 5.0).log10().floor());
    let mult = [1i64, 2, 5, 10]
        .into_iter()
        .find(|m| span / (*m as f64 * mag) <= 6.0)
        .unwrap_or(10);
    let step = mult as f64 * mag;
    // Whole multiples of the magnitude, divided rather than multiplied when
    // it is below one, so that 3 x 0.2 reads 0.6.
    let at = |k: i64| {
        let units = (k * mult) as f64;
        if mag < 1.0 {
            units / (1.0 / mag).round()
        } else {
            units * mag
        }
    };
    let first = (lo / step).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).map(at).collect()
}

fn label(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.0e}")
    } else if a >= 100.0 || v.fract() == 0.0 {
        format!("{v:.0}")
    } else if a >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

/// A line chart of `series` with reference `rules`; an empty chart says so.
pub fn line_chart(c: &Chart<'_>, series: &[Series], rules: &[Rule]) -> String {
    let tf = |y: f64| if c.log_y { y.log10() } else { y };
    let ok = |y: f64| y.is_finite() && (!c.log_y || y > 0.0);
    let xs: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|x| x.is_finite())
        .collect();
    let ys: Vec<f64> = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .chain(rules.iter().map(|r| r.y))
        .filter(|y| ok(*y))
        .map(tf)
        .collect();
    let mut s = format!(
        r#"<svg viewBox="0 0 {W} {H}" width="{W}" height="{H}" role="img" aria-label="{}">"#,
        esc(c.title)
    );
    if xs.is_empty() || ys.is_empty() {
        let _ = write!(
            s,
            r#"<text x="{}" y="{}" text-anchor="middle" class="note">no data</text></svg>"#,
            W / 2.0,
            H / 2.0
        );
        return s;
    }
    let (mut x0, mut x1) = bounds(&xs);
    let (mut y0, mut y1) = bounds(&ys);
    if x1 - x0 < 1e-12 {
        (x0, x1) = (x0 - 0.5, x1 + 0.5);
    }
    if y1 - y0 < 1e-12 {
        let pad = if c.log_y {
            0.5
        } else {
            y0.abs().max(1.0) * 0.1
        };
        (y0, y1) = (y0 - pad, y1 + pad);
    } else {
        let pad = 0.05 * (y1 - y0);
        (y0, y1) = (y0 - pad, y1 + pad);
    }
    let pw = W - LEFT - RIGHT;
    let ph = H - TOP - BOTTOM;
    let px = |x: f64| LEFT + (x - x0) / (x1 - x0) * pw;
    let py = |y: f64| TOP + ph - (tf(y) - y0) / (y1 - y0) * ph;
    let _ = write!(
        s,
        r##"<rect x="{LEFT}" y="{TOP}" width="{pw}" height="{ph}" fill="#fff" stroke="#999"/>"##
    );
    for t in ticks(x0, x1) {
        let x = px(t);
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{:.1}" stroke="#eee"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{}</text>"##,
            TOP + ph,
            TOP + ph + 14.0,
            label(t)
        );
    }
    let y_ticks: Vec<f64> = if c.log_y {
        (y0.ceil() as i32..=y1.floor() as i32)
            .map(|e| 10f64.powi(e))
            .collect()
    } else {
        ticks(y0, y1)
    };
    for t in y_ticks {
        let y = py(t);
        let _ = write!(
            s,
            r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#eee"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            LEFT + pw,
            LEFT - 4.0,
            y + 4.0,
            label(t)
        );
    }
    let _ = write!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text><text transform="translate(14 {:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
        LEFT + pw / 2.0,
        H - 8.0,
        esc(c.x_label),
        TOP + ph / 2.0,
        esc(c.y_label)
    );
    for r in rules.iter().filter(|r| ok(r.y)) {
        let y = py(r.y);
        let _ = write!(
            s,
            r##"<line x1="{LEFT}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#555" stroke-dasharray="5 4"/><text x="{:.1}" y="{:.1}" class="rule">{}</text>"##,
            LEFT + pw,
            LEFT + 4.0,
            y - 4.0,
            esc(&r.label)
        );
    }
    for (k, ser) in series.iter().enumerate() {
        let pts: Vec<(f64, f64)> = ser
            .points
            .iter()
            .filter(|(x, y)| x.is_finite() && ok(*y))
            .map(|(x, y)| (px(*x), py(*y)))
            .collect();
        let path: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
        if pts.len() > 1 {
            let _ = write!(
                s,
                r#"<polyline class="series" points="{}" fill="none" stroke="{}" stroke-width="1.8"/>"#,
                path.join(" "),
                ser.color
            );
        }
        if ser.markers || pts.len() == 1 {
            for (x, y) in &pts {
                let _ = write!(
                    s,
                    r#"<circle class="point" cx="{x:.1}" cy="{y:.1}" r="3" fill="{}"/>"#,
                    ser.color
                );
            }
        }
        let ly = TOP + 12.0 + 16.0 * k as f64;
        let lx = W - RIGHT + 10.0;
        let _ = write!(
            s,
            r#"<rect x="{lx}" y="{:.1}" width="12" height="4" fill="{}"/><text x="{:.1}" y="{ly:.1}">{}</text>"#,
            ly - 5.0,
            ser.color,
            lx + 16.0,
            esc(&ser.name)
        );
    }
    s.push_str("</svg>");
    s
}

fn bounds(v: &[f64]) -> (f64, f64) {
    v.iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        })
}

/// One bar of [`bar_rows`].
pub struct Bar {
    /// Row label.
    pub label: String,
    /// Value in `[0, 1]`.
    pub value: f64,
    /// CSS colour.
    pub color: String,
}

/// Horizontal bars of values in `[0, 1]`, with a dashed threshold.
pub fn bar_rows(title: &str, bars: &[Bar], threshold: Option<(f64, &str)>) -> String {
    let row = 16.0;
    let (left, width) = (230.0, 360.0);
    let h = TOP + row * bars.len().max(1) as f64 + 30.0;
    let mut s = format!(
        r#"<svg viewBox="0 0 {W} {h}" width="{W}" height="{h}" role="img" aria-label="{}">"#,
        esc(title)
    );
    for (k, b) in bars.iter().enumerate() {
        let y = TOP + row * k as f64;
        let v = if b.value.is_finite() {
            b.value.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="end">{}</text><rect class="bar" x="{left}" y="{:.1}" width="{:.1}" height="{:.1}" fill="{}"/><text x="{:.1}" y="{:.1}">{:.3}</text>"#,
            left - 6.0,
            y + 11.0,
            esc(&b.label),
            y + 2.0,
            (v * width).max(0.5),
            row - 4.0,
            b.color,
            left + v * width + 4.0,
            y + 11.0,
            b.value
        );
    }
    let base = TOP + row * bars.len() as f64;
    let _ = write!(
        s,
        r##"<line x1="{left}" y1="{TOP}" x2="{left}" y2="{base:.1}" stroke="#999"/><text x="{left}" y="{:.1}" text-anchor="middle">0</text><text x="{:.1}" y="{:.1}" text-anchor="middle">1</text>"##,
        base + 14.0,
        left + width,
        base + 14.0
    );
    if let Some((t, what)) = threshold {
        let x = left + t * width;
        let _ = write!(
            s,
            r##"<line x1="{x:.1}" y1="{TOP}" x2="{x:.1}" y2="{base:.1}" stroke="#555" stroke-dasharray="4 3"/><text x="{x:.1}" y="{:.1}" class="rule">{}</text>"##,
            base + 26.0,
            esc(what)
        );
    }
    s.push_str("</svg>");
    s
}

/// A top-down picture of one recorded episode: walls, obstacles, every
/// agent's path from a hollow start to a filled end, capture circles at the
/// end, and a cross where each evader was caught.
pub fn episode_picture(sc: &Scenario, ep: &EpisodeLog, title: &str) -> String {
    let size = 300.0;
    let h = sc.half_extent();
    // A margin for the labels and capture circles of agents at the walls.
    let scale = (size - 56.0) / (2.0 * h.x.max(h.y)) as f64;
    let px = |p: Vec2| {
        (
            size / 2.0 + f64::from(p.x) * scale,
            size / 2.0 - f64::from(p.y) * scale,
        )
    };
    let mut s = format!(
        r#"<svg viewBox="0 0 {size} {size}" width="{size}" height="{size}" role="img" aria-label="{}">"#,
        esc(title)
    );
    let (ax, ay) = px(Vec2::new(-h.x, h.y));
    let _ = write!(
        s,
        r##"<rect x="{ax:.1}" y="{ay:.1}" width="{:.1}" height="{:.1}" fill="#fafafa" stroke="#333"/>"##,
        2.0 * f64::from(h.x) * scale,
        2.0 * f64::from(h.y) * scale
    );
    for o in sc.obstacles() {
        match o {
            Obstacle::Circle(c) => {
                let (x, y) = px(c.center);
                let _ = write!(
                    s,
                    r##"<circle class="obstacle" cx="{x:.1}" cy="{y:.1}" r="{:.1}" fill="#888"/>"##,
                    f64::from(c.radius) * scale
                );
            }
            Obstacle::Polygon(p) => {
                let pts: Vec<String> = p
                    .vertices()
                    .iter()
                    .map(|v| {
                        let (x, y) = px(*v);
                        format!("{x:.1},{y:.1}")
                    })
                    .collect();
                let _ = write!(
                    s,
                    r##"<polygon class="obstacle" points="{}" fill="#888"/>"##,
                    pts.join(" ")
                );
            }
        }
    }
    let Some(last) = ep.frames.last() else {
        s.push_str("</svg>");
        return s;
    };
    let radius = f64::from(sc.params().capture_radius) * scale;
    let path = |pick: &dyn Fn(&corral_trainer::record::Frame) -> Vec2, color: &str| {
        let pts: Vec<String> = ep
            .frames
            .iter()
            .map(|f| {
                let (x, y) = px(pick(f));
                format!("{x:.1},{y:.1}")
            })
            .collect();
        format!(
            r#"<polyline class="trajectory" points="{}" fill="none" stroke="{color}" stroke-width="1.6"/>"#,
            pts.join(" ")
        )
    };
    // An agent's trajectory in `color` from a ring at its start; where it
    // ends, in pixels.
    let track = |s: &mut String, pick: &dyn Fn(&corral_trainer::record::Frame) -> Vec2, color| {
        s.push_str(&path(pick, color));
        let (x0, y0) = px(pick(&ep.frames[0]));
        let _ = write!(
            s,
            r#"<circle cx="{x0:.1}" cy="{y0:.1}" r="4" fill="none" stroke="{color}"/>"#
        );
        px(pick(last))
    };
    for i in 0..last.pursuers.len() {
        let color = PALETTE[0];
        let (x1, y1) = track(&mut s, &|f| f.pursuers[i], color);
        let _ = write!(
            s,
            r#"<circle cx="{x1:.1}" cy="{y1:.1}" r="4" fill="{color}"/><circle cx="{x1:.1}" cy="{y1:.1}" r="{radius:.1}" fill="none" stroke="{color}" stroke-opacity="0.4"/><text x="{:.1}" y="{:.1}">P{i}</text>"#,
            x1 + 5.0,
            y1 - 5.0
        );
    }
    for j in 0..last.evaders.len() {
        let color = PALETTE[3];
        let (x1, y1) = track(&mut s, &|f| f.evaders[j], color);
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}">E{j}</text>"#,
            x1 + 5.0,
            y1 + 12.0
        );
        if last.captured[j] {
            let _ = write!(
                s,
                r#"<path class="capture" d="M{:.1},{:.1}L{:.1},{:.1}M{:.1},{:.1}L{:.1},{:.1}" stroke="{color}" stroke-width="2.5"/>"#,
                x1 - 5.0,
                y1 - 5.0,
                x1 + 5.0,
                y1 + 5.0,
                x1 - 5.0,
                y1 + 5.0,
                x1 + 5.0,
                y1 - 5.0
            );
        } else {
            let _ = write!(
                s,
                r#"<circle cx="{x1:.1}" cy="{y1:.1}" r="4" fill="{color}"/>"#
            );
        }
    }
    s.push_str("</svg>");
    s
}

/// One generation's best reward so far, for [`lineage`].
pub struct LineageRow {
    /// Generation.
    pub generation: usize,
    /// The candidate's label.
    pub label: String,
    /// Its success rate and mean capture steps.
    pub success: f64,
    /// Mean capture steps.
    pub steps: f64,
    /// Its reward components.
    pub components: Vec<String>,
    /// How it differs from the previous generation's best (empty: the same).
    pub changes: Vec<String>,
}

/// The reward program's evolution (the paper's Fig. 3): one band per
/// generation with the best program so far, its components and what changed.
pub fn lineage(title: &str, rows: &[LineageRow]) -> String {
    const ROW: f64 = 62.0;
    let height = TOP + 24.0 + ROW * rows.len() as f64;
    let mut s = String::new();
    let _ = write!(
        s,
        r#"<svg viewBox="0 0 {W} {height:.0}" width="{W}" height="{height:.0}" role="img" aria-label="{}">"#,
        esc(title)
    );
    let _ = write!(
        s,
        r##"<text x="8" y="{:.0}" font-weight="bold">{}</text>"##,
        TOP + 4.0,
        esc(title)
    );
    for (k, r) in rows.iter().enumerate() {
        let y = TOP + 20.0 + ROW * k as f64;
        let color = PALETTE[k % PALETTE.len()];
        let _ = write!(
            s,
            r##"<rect class="band" x="4" y="{y:.0}" width="{:.0}" height="{:.0}" fill="{color}" fill-opacity="0.08" stroke="{color}"/>"##,
            W - 8.0,
            ROW - 6.0
        );
        let steps = if r.steps.is_finite() {
            format!("{:.2} steps", r.steps)
        } else {
            "no capture".into()
        };
        let _ = write!(
            s,
            r##"<text x="12" y="{:.0}" font-weight="bold">generation {}: {} ({:.1}% success, {steps})</text>"##,
            y + 16.0,
            r.generation,
            esc(&r.label),
            100.0 * r.success
        );
        let _ = write!(
            s,
            r##"<text x="12" y="{:.0}">components: {}</text>"##,
            y + 33.0,
            esc(&r.components.join(", "))
        );
        let changes = if k == 0 {
            "the first design".to_string()
        } else if r.changes.is_empty() {
            "kept from the generation before".to_string()
        } else {
            r.changes.join("; ")
        };
        let _ = write!(
            s,
            r##"<text x="12" y="{:.0}" fill="{color}">{}</text>"##,
            y + 50.0,
            esc(&changes)
        );
    }
    s.push_str("</svg>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(ticks(0.0, 1.0), [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]);
        let t = ticks(3.0, 48.0);
        assert!(t.first().unwrap() >= &3.0 && t.last().unwrap() <= &48.0 && t.len() >= 4);
        assert_eq!(label(0.25), "0.25");
        assert_eq!(label(2e-6), "2e-6");
    }

    #[test]
    fn a_chart_without_data_says_so() {
        let c = Chart {
            title: "t",
            x_label: "x",
            y_label: "y",
            log_y: true,
        };
        let s = line_chart(&c, &[], &[]);
        assert!(s.contains("no data"));
        let series = Series {
            name: "a <b>".into(),
            color: "#000".into(),
            points: vec![(1.0, 0.5), (2.0, 0.25)],
            markers: true,
        };
        let s = line_chart(&c, &[series], &[]);
        assert!(s.contains("a &lt;b&gt;") && s.contains("<polyline"));
    }
}
