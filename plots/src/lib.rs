//! PNG charts from plain series — lines, bars, distributions and a top-down map — so that the
//! report code says what to show and this crate how to draw it (plotters, bitmap backend).

mod font;
mod map;

use std::ops::Range;
use std::path::{Path, PathBuf};

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

pub use font::{ensure_font, FONT_ENV};
pub use map::{map, map_size, Map, Shape, MAP_WIDTH};
pub use plotters::style::colors::{BLACK, BLUE, GREEN, RED, WHITE};
pub use plotters::style::{Color, RGBAColor, RGBColor};

#[derive(Clone, Debug, thiserror::Error)]
pub enum PlotError {
    #[error(
        "no TrueType font to draw text with (tried {tried}); install Debian's fonts-dejavu-core \
         or set {FONT_ENV} to a .ttf file"
    )]
    NoFont { tried: String },
    #[error("{path}: the font is not a TrueType or OpenType font")]
    BadFont { path: PathBuf },
    #[error("{path}: {message}")]
    Draw { path: PathBuf, message: String },
    #[error("{what}: nothing to plot")]
    Empty { what: String },
}

impl PlotError {
    fn draw(path: &Path, e: impl std::fmt::Display) -> Self {
        PlotError::Draw {
            path: path.to_path_buf(),
            message: e.to_string(),
        }
    }
}

pub type Result<T> = std::result::Result<T, PlotError>;

/// Tableau's ten colours: distinct for up to ten series, then they repeat.
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Pixel size of every chart but the map.
pub const CHART_SIZE: (u32, u32) = (960, 600);

const FONT: &str = "sans-serif";

/// One line of a line chart.
#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    /// Dashed lines are drawn thinner and lighter (the also-rans).
    pub faint: bool,
}

/// Lines over a common x axis, with optional horizontal reference lines (a threshold).
#[derive(Clone, Debug, Default)]
pub struct LineChart {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    /// (y, label): a dashed horizontal line across the chart.
    pub thresholds: Vec<(f64, String)>,
    /// Fixed y range; otherwise from the data (and thresholds).
    pub y_range: Option<Range<f64>>,
    /// Whole-number x ticks (observation indices).
    pub integer_x: bool,
}

/// Pads a data range so that nothing sits on the frame; a single value gets a unit range.
fn padded(lo: f64, hi: f64) -> Range<f64> {
    if !lo.is_finite() || !hi.is_finite() {
        return 0.0..1.0;
    }
    let span = hi - lo;
    if span <= f64::EPSILON * hi.abs().max(1.0) {
        return (lo - 0.5)..(hi + 0.5);
    }
    (lo - 0.05 * span)..(hi + 0.05 * span)
}

fn finite(points: &[(f64, f64)]) -> impl Iterator<Item = (f64, f64)> + '_ {
    points
        .iter()
        .copied()
        .filter(|(x, y)| x.is_finite() && y.is_finite())
}

fn open(path: &Path, size: (u32, u32)) -> Result<DrawingArea<BitMapBackend<'_>, Shift>> {
    ensure_font()?;
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| PlotError::draw(path, e))?;
    Ok(root)
}

pub fn line_chart(path: &Path, chart: &LineChart) -> Result<()> {
    let all: Vec<(f64, f64)> = chart
        .series
        .iter()
        .flat_map(|s| finite(&s.points))
        .collect();
    if all.is_empty() {
        return Err(PlotError::Empty {
            what: chart.title.clone(),
        });
    }
    let (x0, x1) = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.0), b.max(p.0))
        });
    let y_range = chart.y_range.clone().unwrap_or_else(|| {
        let ys = all
            .iter()
            .map(|p| p.1)
            .chain(chart.thresholds.iter().map(|t| t.0));
        let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| {
            (a.min(y), b.max(y))
        });
        padded(lo, hi)
    });
    let x_range = if chart.integer_x {
        (x0 - 0.3)..(x1 + 0.3)
    } else {
        padded(x0, x1)
    };
    let err = |e: &dyn std::fmt::Display| PlotError::draw(path, e);
    let root = open(path, CHART_SIZE)?;
    let mut ctx = ChartBuilder::on(&root)
        .caption(&chart.title, (FONT, 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range.clone(), y_range.clone())
        .map_err(|e| err(&e))?;
    let whole = |x: &f64| {
        if (x - x.round()).abs() < 1e-6 {
            format!("{}", x.round() as i64)
        } else {
            String::new()
        }
    };
    let span = (x_range.end - x_range.start).round().max(1.0) as usize;
    let mut mesh = ctx.configure_mesh();
    mesh.x_desc(&chart.x_label)
        .y_desc(&chart.y_label)
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 17));
    if chart.integer_x {
        mesh.x_labels(span + 2).x_label_formatter(&whole);
    }
    mesh.draw().map_err(|e| err(&e))?;
    for (y, label) in &chart.thresholds {
        let line = vec![(x_range.start, *y), (x_range.end, *y)];
        let style = ShapeStyle::from(&BLACK.mix(0.7)).stroke_width(2);
        ctx.draw_series(DashedLineSeries::new(line, 8, 6, style))
            .map_err(|e| err(&e))?
            .label(label.as_str())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], BLACK.mix(0.7).stroke_width(2))
            });
    }
    for (i, s) in chart.series.iter().enumerate() {
        let c = colour(i);
        let (width, alpha) = if s.faint { (1, 0.55) } else { (3, 1.0) };
        let style = c.mix(alpha).stroke_width(width);
        let pts: Vec<(f64, f64)> = finite(&s.points).collect();
        ctx.draw_series(LineSeries::new(pts.clone(), style))
            .map_err(|e| err(&e))?
            .label(s.label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        ctx.draw_series(
            pts.iter()
                .map(|&p| Circle::new(p, width + 2, c.mix(alpha).filled())),
        )
        .map_err(|e| err(&e))?;
    }
    ctx.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font((FONT, 13))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// One bar per name; `note` is printed above each bar (a count, a percentage).
#[derive(Clone, Debug, Default)]
pub struct BarChart {
    pub title: String,
    pub y_label: String,
    pub bars: Vec<(String, f64, String)>,
    pub y_range: Option<Range<f64>>,
}

/// Whole-number ticks for categories at 0, 1, …: names under the bars, nothing elsewhere.
fn category_labels(names: &[String]) -> impl Fn(&f64) -> String + '_ {
    move |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            names.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    }
}

/// Axes for categories at x = 0, 1, …, named under each, with a numeric y axis.
fn category_axes<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    path: &Path,
    title: &str,
    y_label: &str,
    names: &[String],
    y_range: Range<f64>,
) -> Result<ChartContext<'a, BitMapBackend<'b>, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let err = |e: &dyn std::fmt::Display| PlotError::draw(path, e);
    let n = names.len();
    let mut ctx = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.6..(n as f64 - 0.4), y_range)
        .map_err(|e| err(&e))?;
    let labels = category_labels(names);
    ctx.configure_mesh()
        .disable_x_mesh()
        .x_labels(n * 2 + 1)
        .x_label_formatter(&labels)
        .y_desc(y_label)
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 17))
        .draw()
        .map_err(|e| err(&e))?;
    Ok(ctx)
}

pub fn bar_chart(path: &Path, chart: &BarChart) -> Result<()> {
    if chart.bars.is_empty() {
        return Err(PlotError::Empty {
            what: chart.title.clone(),
        });
    }
    let top = chart
        .bars
        .iter()
        .map(|b| b.1)
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let y_range = chart.y_range.clone().unwrap_or(0.0..(top * 1.15).max(1e-9));
    let names: Vec<String> = chart.bars.iter().map(|b| b.0.clone()).collect();
    let err = |e: &dyn std::fmt::Display| PlotError::draw(path, e);
    let root = open(path, CHART_SIZE)?;
    let mut ctx = category_axes(
        &root,
        path,
        &chart.title,
        &chart.y_label,
        &names,
        y_range.clone(),
    )?;
    for (i, (_, value, note)) in chart.bars.iter().enumerate() {
        let x = i as f64;
        let v = if value.is_finite() { *value } else { 0.0 };
        ctx.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.32, y_range.start), (x + 0.32, v)],
            colour(i).filled(),
        )))
        .map_err(|e| err(&e))?;
        // Text hangs from its anchor: lift it clear of the bar.
        let above = v + 0.06 * (y_range.end - y_range.start);
        ctx.draw_series(std::iter::once(Text::new(
            note.clone(),
            (x - 0.12, above),
            (FONT, 16).into_font().color(&BLACK),
        )))
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// Per group, every value as a dot and the quartiles as a box with the median marked.
#[derive(Clone, Debug, Default)]
pub struct Distribution {
    pub title: String,
    pub y_label: String,
    pub groups: Vec<(String, Vec<f64>)>,
}

/// The q-quantile of sorted values, interpolated linearly.
pub fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let at = q.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, hi) = (at.floor() as usize, at.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (at - lo as f64)
}

pub fn distribution(path: &Path, chart: &Distribution) -> Result<()> {
    let all: Vec<f64> = chart
        .groups
        .iter()
        .flat_map(|g| g.1.iter().copied())
        .filter(|v| v.is_finite())
        .collect();
    if all.is_empty() {
        return Err(PlotError::Empty {
            what: chart.title.clone(),
        });
    }
    let hi = all.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let lo = all.iter().copied().fold(f64::INFINITY, f64::min).min(0.0);
    let y_range = padded(lo, hi);
    let names: Vec<String> = chart.groups.iter().map(|g| g.0.clone()).collect();
    let err = |e: &dyn std::fmt::Display| PlotError::draw(path, e);
    let root = open(path, CHART_SIZE)?;
    let mut ctx = category_axes(&root, path, &chart.title, &chart.y_label, &names, y_range)?;
    for (i, (_, values)) in chart.groups.iter().enumerate() {
        let mut v: Vec<f64> = values.iter().copied().filter(|v| v.is_finite()).collect();
        if v.is_empty() {
            continue;
        }
        v.sort_by(f64::total_cmp);
        let x = i as f64;
        let c = colour(i);
        let (q1, med, q3) = (quantile(&v, 0.25), quantile(&v, 0.5), quantile(&v, 0.75));
        ctx.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.25, q1), (x + 0.25, q3)],
            c.mix(0.25).filled(),
        )))
        .map_err(|e| err(&e))?;
        ctx.draw_series(std::iter::once(PathElement::new(
            vec![(x - 0.25, med), (x + 0.25, med)],
            c.stroke_width(3),
        )))
        .map_err(|e| err(&e))?;
        // Dots spread across the box by rank (deterministic, unlike jitter).
        let k = v.len().max(2) as f64 - 1.0;
        ctx.draw_series(v.iter().enumerate().map(|(j, &y)| {
            let dx = -0.2 + 0.4 * j as f64 / k;
            Circle::new((x + dx, y), 3, c.filled())
        }))
        .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}

/// An image of `width × height` pixels, row after row, with polylines drawn over it (pixel
/// coordinates): a labelled depth image with outlines. No text, so no font is needed.
pub fn raster(
    path: &Path,
    width: u32,
    height: u32,
    pixels: &[RGBColor],
    lines: &[(Vec<(i32, i32)>, RGBColor)],
) -> Result<()> {
    if width == 0 || height == 0 || pixels.len() != (width as usize) * (height as usize) {
        return Err(PlotError::Empty {
            what: format!("a {width} × {height} image of {} pixels", pixels.len()),
        });
    }
    let root = BitMapBackend::new(path, (width, height)).into_drawing_area();
    for (i, c) in pixels.iter().enumerate() {
        let (x, y) = ((i % width as usize) as i32, (i / width as usize) as i32);
        root.draw_pixel((x, y), c)
            .map_err(|e| PlotError::draw(path, e))?;
    }
    for (points, colour) in lines {
        root.draw(&PathElement::new(points.clone(), colour.stroke_width(2)))
            .map_err(|e| PlotError::draw(path, e))?;
    }
    root.present().map_err(|e| PlotError::draw(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Width and height from a PNG's IHDR, after checking the signature.
    pub(crate) fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(
            &bytes[..8],
            b"\x89PNG\r\n\x1a\n",
            "{} is not a PNG",
            path.display()
        );
        assert_eq!(&bytes[12..16], b"IHDR");
        let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
        (be(16), be(20))
    }

    #[test]
    fn quantiles_interpolate() {
        let v = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&v, 0.0), 1.0);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert!((quantile(&v, 0.5) - 2.5).abs() < 1e-12);
        assert!(quantile(&[], 0.5).is_nan());
    }

    #[test]
    fn padded_ranges_contain_their_data() {
        let r = padded(2.0, 2.0);
        assert!(r.start < 2.0 && r.end > 2.0);
        let r = padded(0.0, 10.0);
        assert!(r.start < 0.0 && r.end > 10.0);
        assert_eq!(padded(f64::NAN, 1.0), 0.0..1.0);
    }

    #[test]
    fn each_chart_writes_a_png_of_its_size_and_empty_data_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let lines = dir.path().join("lines.png");
        line_chart(
            &lines,
            &LineChart {
                title: "f per observation".into(),
                x_label: "observation".into(),
                y_label: "f".into(),
                series: vec![Series {
                    label: "greedy".into(),
                    points: vec![(1.0, 0.1), (2.0, 0.5), (3.0, f64::NAN), (4.0, 0.9)],
                    faint: false,
                }],
                thresholds: vec![(0.8, "Q".into())],
                y_range: Some(0.0..1.0),
                integer_x: true,
            },
        )
        .unwrap();
        assert_eq!(png_size(&lines), CHART_SIZE);
        let bars = dir.path().join("bars.png");
        bar_chart(
            &bars,
            &BarChart {
                title: "success".into(),
                y_label: "%".into(),
                bars: vec![
                    ("greedy".into(), 100.0, "4/4".into()),
                    ("bfs".into(), 75.0, "3/4".into()),
                ],
                y_range: Some(0.0..110.0),
            },
        )
        .unwrap();
        assert_eq!(png_size(&bars), CHART_SIZE);
        let dist = dir.path().join("dist.png");
        distribution(
            &dist,
            &Distribution {
                title: "cost".into(),
                y_label: "s".into(),
                groups: vec![
                    ("greedy".into(), vec![3.0, 4.0, 9.0]),
                    ("bfs".into(), vec![5.0]),
                ],
            },
        )
        .unwrap();
        assert_eq!(png_size(&dist), CHART_SIZE);
        let empty = LineChart {
            title: "nothing".into(),
            ..Default::default()
        };
        assert!(matches!(
            line_chart(&dir.path().join("e.png"), &empty),
            Err(PlotError::Empty { .. })
        ));
    }
}
