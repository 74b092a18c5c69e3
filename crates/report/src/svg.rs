//! Inline SVG figures: a joint's regressed and executed positions over
//! time, and the run's timeline of steps and their stages.

use pa_core::Trajectory;

use crate::html::esc;

/// Colour of the regressed (read from the video) curve.
pub const REGRESSED: &str = "#e67e22";
/// Colour of the executed (measured on the robot) curve.
pub const EXECUTED: &str = "#2471a3";

/// One small plot per joint: the regressed positions against the executed
/// ones, each over its own duration (the executed motion is time-scaled to
/// the robot's limits, so both run from start to end of the plot).
pub fn joint_plots(regressed: &Trajectory, executed: Option<&Trajectory>) -> Vec<String> {
    regressed
        .joint_names
        .iter()
        .map(|name| {
            let series = |t: &Trajectory| -> Option<Vec<(f64, f64)>> {
                let col = t.joint_names.iter().position(|n| n == name)?;
                let end = t.times_s.last().copied().unwrap_or(0.0).max(1e-9);
                Some(
                    t.times_s
                        .iter()
                        .zip(&t.positions)
                        .filter_map(|(&time, p)| p.get(col).map(|&v| (time / end, v)))
                        .filter(|(a, b)| a.is_finite() && b.is_finite())
                        .collect(),
                )
            };
            let reg = series(regressed).unwrap_or_default();
            let exe = executed.and_then(series).unwrap_or_default();
            plot(
                name,
                &[(&reg[..], REGRESSED, "4 3"), (&exe[..], EXECUTED, "")],
            )
        })
        .collect()
}

/// "video 2.0 s, executed 9.6 s": the durations behind the plots' shared axis.
pub fn durations_note(regressed: &Trajectory, executed: Option<&Trajectory>) -> String {
    let end = |t: &Trajectory| t.times_s.last().copied().unwrap_or(0.0);
    match executed {
        Some(e) => format!("video {:.1} s, executed {:.1} s", end(regressed), end(e)),
        None => format!("video {:.1} s, not executed", end(regressed)),
    }
}

/// A curve: its points, colour and dash pattern.
type Curve<'a> = (&'a [(f64, f64)], &'a str, &'a str);

fn plot(title: &str, lines: &[Curve]) -> String {
    let (w, h) = (270.0, 120.0);
    let (left, right, top, bottom) = (44.0, 8.0, 18.0, 18.0);
    let all: Vec<(f64, f64)> = lines
        .iter()
        .flat_map(|(l, _, _)| l.iter().copied())
        .collect();
    if all.is_empty() {
        return format!(
            "<svg viewBox=\"0 0 {w} {h}\" xmlns=\"http://www.w3.org/2000/svg\"><text x=\"4\" y=\"13\" font-size=\"11\">{}: no data</text></svg>",
            esc(title)
        );
    }
    let mut lo = all.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    let mut hi = all.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    if hi - lo < 1e-3 {
        lo -= 0.05;
        hi += 0.05;
    }
    let x = |t: f64| left + (w - left - right) * t;
    let y = |v: f64| top + (h - top - bottom) * (1.0 - (v - lo) / (hi - lo));
    let mut s = format!(
        "<svg viewBox=\"0 0 {w} {h}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\">\
<text x=\"{left}\" y=\"12\" font-size=\"11\" font-weight=\"600\">{}</text>\
<rect x=\"{left}\" y=\"{top}\" width=\"{}\" height=\"{}\" fill=\"#fff\" stroke=\"#ccd\"/>\
<text x=\"{}\" y=\"{}\" font-size=\"9\" text-anchor=\"end\">{hi:.2}</text>\
<text x=\"{}\" y=\"{}\" font-size=\"9\" text-anchor=\"end\">{lo:.2}</text>\
<text x=\"{}\" y=\"{}\" font-size=\"9\" text-anchor=\"end\">end</text>\
<text x=\"{left}\" y=\"{}\" font-size=\"9\">start</text>",
        esc(title),
        w - left - right,
        h - top - bottom,
        left - 3.0,
        top + 8.0,
        left - 3.0,
        h - bottom,
        w - right,
        h - 5.0,
        h - 5.0,
    );
    for (line, colour, dash) in lines {
        if line.is_empty() {
            continue;
        }
        let points: Vec<String> = line
            .iter()
            .map(|&(t, v)| format!("{:.1},{:.1}", x(t), y(v)))
            .collect();
        s.push_str(&format!(
            "<polyline fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.6\" stroke-dasharray=\"{dash}\" points=\"{}\"/>",
            points.join(" ")
        ));
    }
    s.push_str("</svg>");
    s
}

/// One bar of the timeline.
pub struct Bar {
    /// Label, e.g. "1.2".
    pub label: String,
    /// Start, seconds after the run started.
    pub start_s: f64,
    /// Stages with their durations, seconds.
    pub stages: Vec<(String, f64)>,
    /// Total duration, seconds.
    pub duration_s: f64,
    /// Verdict word (its colour).
    pub verdict: String,
}

/// The steps on a time axis, each split into its stages.
pub fn timeline(bars: &[Bar]) -> String {
    let end = bars
        .iter()
        .map(|b| b.start_s + b.duration_s)
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let (w, row, left, right) = (1100.0, 22.0, 70.0, 130.0);
    let h = 30.0 + row * bars.len() as f64;
    let x = |t: f64| left + (w - left - right) * t / end;
    let decimals = if end < 10.0 { 1 } else { 0 };
    let mut s = format!(
        "<svg viewBox=\"0 0 {w} {h}\" xmlns=\"http://www.w3.org/2000/svg\" font-family=\"sans-serif\" font-size=\"11\">"
    );
    for (i, b) in bars.iter().enumerate() {
        let y = 4.0 + row * i as f64;
        s.push_str(&format!(
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
            left - 6.0,
            y + 13.0,
            esc(&b.label)
        ));
        let mut t = b.start_s;
        for (k, (stage, d)) in b.stages.iter().enumerate() {
            let shade = if k % 2 == 0 { 1.0 } else { 0.75 };
            s.push_str(&format!(
                "<rect x=\"{:.1}\" y=\"{y}\" width=\"{:.1}\" height=\"16\" fill=\"{}\" fill-opacity=\"{shade}\"><title>{}: {d:.2} s</title></rect>",
                x(t),
                (x(t + d) - x(t)).max(0.5),
                verdict_colour(&b.verdict),
                esc(stage)
            ));
            t += d;
        }
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{}\">{} · {:.1} s</text>",
            x(b.start_s + b.duration_s) + 4.0,
            y + 13.0,
            esc(&b.verdict),
            b.duration_s
        ));
    }
    let axis_y = 8.0 + row * bars.len() as f64;
    s.push_str(&format!(
        "<line x1=\"{left}\" y1=\"{axis_y}\" x2=\"{}\" y2=\"{axis_y}\" stroke=\"#889\"/>",
        w - right
    ));
    for k in 0..=5 {
        let t = end * k as f64 / 5.0;
        s.push_str(&format!(
            "<text x=\"{:.1}\" y=\"{}\" text-anchor=\"middle\">{t:.decimals$} s</text>",
            x(t),
            axis_y + 14.0
        ));
    }
    s.push_str("</svg>");
    s
}

fn verdict_colour(verdict: &str) -> &'static str {
    match verdict {
        "continue" => "#2e8b57",
        "retry" => "#d98a00",
        "replan" => "#3a6fd8",
        "abort" => "#c0392b",
        _ => "#777",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_plot_per_joint_with_both_curves() {
        let t = |v: f64| Trajectory {
            joint_names: vec!["a".into(), "b".into()],
            times_s: vec![0.0, 0.5, 1.0],
            positions: vec![vec![0.0, v], vec![0.5, v], vec![1.0, v]],
        };
        let plots = joint_plots(&t(0.2), Some(&t(0.3)));
        assert_eq!(plots.len(), 2);
        assert_eq!(plots[0].matches("<polyline").count(), 2);
        assert!(plots[1].contains(">b<"));
        assert_eq!(
            joint_plots(&t(0.2), None)[0].matches("<polyline").count(),
            1
        );
    }

    #[test]
    fn the_timeline_has_a_segment_per_stage() {
        let svg = timeline(&[Bar {
            label: "1.1".into(),
            start_s: 0.5,
            stages: vec![("generate".into(), 1.0), ("execute".into(), 2.0)],
            duration_s: 3.0,
            verdict: "retry".into(),
        }]);
        assert_eq!(svg.matches("<rect").count(), 2);
        assert!(svg.contains("generate: 1.00 s") && svg.contains("retry · 3.0 s"));
    }
}
