//! The evaluation's plots, each written as PNG and SVG. Text is drawn with
//! a font shipped in the crate (DejaVu Sans), so no system font is needed.

use std::path::Path;
use std::sync::Once;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use crate::stats::{Interval, SurvivalStep};

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot {path}: {message}")]
pub struct PlotError {
    path: String,
    message: String,
}

fn register_font() {
    REGISTER.call_once(|| {
        // The bytes are a valid TrueType file shipped with the crate.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const SIZE: (u32, u32) = (900, 560);
const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

fn failure(path: &Path, message: impl ToString) -> PlotError {
    PlotError {
        path: path.display().to_string(),
        message: message.to_string(),
    }
}

/// Writes an RGB buffer of `SIZE` as PNG.
fn write_png(path: &Path, rgb: Vec<u8>) -> Result<(), PlotError> {
    let image = image::RgbImage::from_raw(SIZE.0, SIZE.1, rgb)
        .ok_or_else(|| failure(path, "drawing buffer of the wrong size"))?;
    image.save(path).map_err(|e| failure(path, e))
}

/// Draws with `$draw(root, args...)` into `stem.png` and `stem.svg`.
macro_rules! png_and_svg {
    ($stem:expr, $draw:ident ( $($arg:expr),* )) => {{
        register_font();
        let png = $stem.with_extension("png");
        // Drawn into memory and encoded here: plotters' own encoder would
        // bring a second version of the image crate into the build.
        let mut rgb = vec![0u8; (SIZE.0 * SIZE.1 * 3) as usize];
        {
            let root = BitMapBackend::with_buffer(&mut rgb, SIZE).into_drawing_area();
            root.fill(&WHITE).map_err(|e| failure(&png, e))?;
            $draw(&root, $($arg),*).map_err(|m| failure(&png, m))?;
            root.present().map_err(|e| failure(&png, e))?;
        }
        write_png(&png, rgb)?;
        let svg = $stem.with_extension("svg");
        let root = SVGBackend::new(&svg, SIZE).into_drawing_area();
        root.fill(&WHITE).map_err(|e| failure(&svg, e))?;
        $draw(&root, $($arg),*).map_err(|m| failure(&svg, m))?;
        root.present().map_err(|e| failure(&svg, e))?;
        Ok(())
    }};
}

/// A vertical error bar at `x` for an interval in percent, kept within 0-100.
fn percent_error_bar(
    x: f64,
    i: &Interval,
    style: ShapeStyle,
    width: u32,
) -> ErrorBar<f64, f64, plotters::element::ErrorBarOrientV<f64, f64>> {
    ErrorBar::new_vertical(
        x,
        i.lower.clamp(0.0, 100.0),
        i.estimate.clamp(0.0, 100.0),
        i.upper.clamp(0.0, 100.0),
        style,
        width,
    )
}

/// Mean success (percent) per configuration with its 95% interval as error
/// bars.
pub fn success_with_ci(
    stem: &Path,
    title: &str,
    items: &[(String, Interval)],
) -> Result<(), PlotError> {
    png_and_svg!(stem, draw_success_with_ci(title, items))
}

fn draw_success_with_ci<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    items: &[(String, Interval)],
) -> Result<(), String> {
    let names: Vec<&String> = items.iter().map(|i| &i.0).collect();
    let mut chart = percent_by_category(root, title, &names, "success (%)")?;
    for (k, (_, i)) in items.iter().enumerate() {
        let x = k as f64;
        let color = COLORS[k % COLORS.len()];
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(x - 0.3, 0.0), (x + 0.3, i.estimate.clamp(0.0, 100.0))],
                color.mix(0.7).filled(),
            )))
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(std::iter::once(percent_error_bar(
                x,
                i,
                BLACK.stroke_width(2),
                12,
            )))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Per-task success rates (percent) of each platform as box plots.
pub fn success_boxes(
    stem: &Path,
    title: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<(), PlotError> {
    png_and_svg!(stem, draw_success_boxes(title, groups))
}

fn draw_success_boxes<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    groups: &[(String, Vec<f64>)],
) -> Result<(), String> {
    let names: Vec<&String> = groups.iter().map(|g| &g.0).collect();
    let mut chart = percent_by_category(root, title, &names, "success per task (%)")?;
    for (k, (_, values)) in groups.iter().enumerate() {
        let Some(b) = BoxStats::of(values) else {
            continue;
        };
        let (x, color) = (k as f64, COLORS[k % COLORS.len()]);
        let style = color.stroke_width(2);
        let line = |a: (f64, f64), c: (f64, f64)| PathElement::new(vec![a, c], style);
        chart
            .draw_series([
                line((x - 0.2, b.q1), (x + 0.2, b.q1)),
                line((x - 0.2, b.q3), (x + 0.2, b.q3)),
                line((x - 0.2, b.q1), (x - 0.2, b.q3)),
                line((x + 0.2, b.q1), (x + 0.2, b.q3)),
                line((x - 0.2, b.median), (x + 0.2, b.median)),
                line((x, b.q3), (x, b.high)),
                line((x, b.q1), (x, b.low)),
                line((x - 0.1, b.high), (x + 0.1, b.high)),
                line((x - 0.1, b.low), (x + 0.1, b.low)),
            ])
            .map_err(|e| e.to_string())?;
        chart
            .draw_series(b.outliers.iter().map(|&v| Circle::new((x, v), 4, style)))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A chart with one column per named category and 0-100% upward, its axes
/// drawn.
fn percent_by_category<'a, DB: DrawingBackend>(
    root: &'a DrawingArea<DB, Shift>,
    title: &str,
    names: &[&String],
    y_desc: &str,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>, String> {
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..names.len() as f64 - 0.5, 0f64..100f64)
        .map_err(|e| e.to_string())?;
    // The label of the category at `x`, blank between categories.
    let label = |x: &f64| {
        let k = x.round();
        if (x - k).abs() > 1e-6 || k < 0.0 {
            return String::new();
        }
        names
            .get(k as usize)
            .map(|n| n.to_string())
            .unwrap_or_default()
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(names.len().max(1))
        .x_label_formatter(&label)
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(chart)
}

/// Tukey box-plot numbers: quartiles by linear interpolation, whiskers to
/// the most extreme values within 1.5 IQR, the rest as outliers.
struct BoxStats {
    q1: f64,
    median: f64,
    q3: f64,
    low: f64,
    high: f64,
    outliers: Vec<f64>,
}

impl BoxStats {
    fn of(values: &[f64]) -> Option<Self> {
        let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let quantile = |q: f64| {
            let pos = q * (v.len() - 1) as f64;
            let (i, f) = (pos.floor() as usize, pos.fract());
            v[i] + f * (v[(i + 1).min(v.len() - 1)] - v[i])
        };
        let (q1, median, q3) = (quantile(0.25), quantile(0.5), quantile(0.75));
        let (lo_fence, hi_fence) = (q1 - 1.5 * (q3 - q1), q3 + 1.5 * (q3 - q1));
        let inside: Vec<f64> = v
            .iter()
            .copied()
            .filter(|x| (lo_fence..=hi_fence).contains(x))
            .collect();
        Some(Self {
            q1,
            median,
            q3,
            low: inside.first().copied().unwrap_or(q1),
            high: inside.last().copied().unwrap_or(q3),
            outliers: v
                .iter()
                .copied()
                .filter(|x| !(lo_fence..=hi_fence).contains(x))
                .collect(),
        })
    }
}

/// Kaplan-Meier curves: the fraction of tasks still unsolved after n attempts.
pub fn survival_curves(
    stem: &Path,
    title: &str,
    curves: &[(String, Vec<SurvivalStep>)],
    max_attempts: f64,
) -> Result<(), PlotError> {
    png_and_svg!(stem, draw_survival_curves(title, curves, max_attempts))
}

fn draw_survival_curves<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    curves: &[(String, Vec<SurvivalStep>)],
    max_attempts: f64,
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..max_attempts, 0f64..1.05f64)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("attempts")
        .y_desc("fraction of tasks unsolved")
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    for (k, (name, steps)) in curves.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let mut points = vec![(0.0, 1.0)];
        let mut s = 1.0;
        for st in steps {
            points.push((st.time, s));
            s = st.survival;
            points.push((st.time, s));
        }
        points.push((max_attempts, s));
        chart
            .draw_series(LineSeries::new(points, color.stroke_width(3)))
            .map_err(|e| e.to_string())?
            .label(name.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

/// A measured quantity (percent, with its 95% interval) against the
/// accuracy of a critic, with reference methods as horizontal lines.
pub fn against_accuracy(
    stem: &Path,
    title: &str,
    y_desc: &str,
    points: &[(f64, Interval)],
    references: &[(String, f64)],
) -> Result<(), PlotError> {
    png_and_svg!(
        stem,
        draw_against_accuracy(title, y_desc, points, references)
    )
}

fn draw_against_accuracy<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    y_desc: &str,
    points: &[(f64, Interval)],
    references: &[(String, f64)],
) -> Result<(), String> {
    let mut chart = ChartBuilder::on(root)
        .caption(title, ("sans-serif", 22))
        .margin(20)
        .x_label_area_size(50)
        .y_label_area_size(60)
        .build_cartesian_2d(0.45f64..1.05f64, 0f64..105f64)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc("critic accuracy (probability it reports what rehearsal would)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    let color = COLORS[0];
    chart
        .draw_series(LineSeries::new(
            points.iter().map(|(x, i)| (*x, i.estimate)),
            color.stroke_width(3),
        ))
        .map_err(|e| e.to_string())?
        .label("K = 4 with a critic of this accuracy")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(3)));
    for (x, i) in points {
        chart
            .draw_series(std::iter::once(percent_error_bar(
                *x,
                i,
                color.stroke_width(2),
                10,
            )))
            .map_err(|e| e.to_string())?;
    }
    for (k, (name, y)) in references.iter().enumerate() {
        let c = COLORS[(k + 1) % COLORS.len()];
        chart
            .draw_series(LineSeries::new([(0.45, *y), (1.05, *y)], c.stroke_width(2)))
            .map_err(|e| e.to_string())?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 16))
        .draw()
        .map_err(|e| e.to_string())?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::paper::recompute;

    #[test]
    fn box_whiskers_end_at_data_points() {
        // UR3 row of Table II: whiskers at the extreme values, none beyond.
        let b = BoxStats::of(&crate::published::TABLE_II[0].1).unwrap();
        assert_eq!((b.low, b.high), (6.0, 73.0));
        // numpy.percentile(row, [25, 50, 75]) gives 12, 37, 43.
        assert_eq!((b.q1, b.median, b.q3), (12.0, 37.0, 43.0));
        assert!(b.outliers.is_empty());
        let o = BoxStats::of(&[1.0, 2.0, 3.0, 4.0, 100.0]).unwrap();
        assert_eq!(o.outliers, vec![100.0]);
        assert_eq!(o.high, 4.0);
    }

    #[test]
    fn writes_png_and_svg_with_text() {
        let dir = tempfile::tempdir().unwrap();
        let p = recompute();
        success_with_ci(
            &dir.path().join("methods"),
            "Success by method",
            &p.method_means,
        )
        .unwrap();
        let boxes: Vec<(String, Vec<f64>)> = crate::published::TABLE_II
            .iter()
            .map(|(n, r)| (n.to_string(), r.to_vec()))
            .collect();
        success_boxes(&dir.path().join("platforms"), "Success by platform", &boxes).unwrap();
        let curves: Vec<(String, Vec<SurvivalStep>)> = p
            .trials
            .iter()
            .map(|t| (t.platform.clone(), t.survival.clone().unwrap_or_default()))
            .collect();
        survival_curves(
            &dir.path().join("survival"),
            "Unsolved after n attempts",
            &curves,
            10.0,
        )
        .unwrap();
        for stem in ["methods", "platforms", "survival"] {
            let png = std::fs::read(dir.path().join(format!("{stem}.png"))).unwrap();
            assert_eq!(&png[1..4], b"PNG");
            let svg = std::fs::read_to_string(dir.path().join(format!("{stem}.svg"))).unwrap();
            assert!(svg.starts_with("<svg"), "{stem}");
            // Titles are drawn as text, with the shipped font.
            assert!(svg.contains("<text"), "{stem}");
        }
        let svg = std::fs::read_to_string(dir.path().join("survival.svg")).unwrap();
        assert!(svg.contains("Unitree G1"));
    }
}
