//! A top-down map in metres, equal scale on both axes: polygons, arrows, dots and labels.

use std::path::Path;

use plotters::prelude::*;

use crate::{open, PlotError, Result, FONT};

/// What to draw, in world coordinates (metres).
#[derive(Clone, Debug)]
pub enum Shape {
    /// A closed outline, filled and/or stroked.
    Polygon {
        points: Vec<(f64, f64)>,
        fill: Option<RGBAColor>,
        stroke: Option<RGBAColor>,
    },
    /// A disc of a radius in metres.
    Disc {
        centre: (f64, f64),
        radius: f64,
        fill: Option<RGBAColor>,
        stroke: Option<RGBAColor>,
    },
    Arrow {
        from: (f64, f64),
        to: (f64, f64),
        colour: RGBAColor,
    },
    /// A thick segment (a gripper's closing line).
    Line {
        from: (f64, f64),
        to: (f64, f64),
        colour: RGBAColor,
    },
    /// A dot of a size in pixels, whatever the scale.
    Dot {
        at: (f64, f64),
        pixels: u32,
        colour: RGBAColor,
    },
    Label {
        at: (f64, f64),
        text: String,
        colour: RGBAColor,
    },
}

impl Shape {
    fn extent(&self) -> Vec<(f64, f64)> {
        match self {
            Shape::Polygon { points, .. } => points.clone(),
            Shape::Disc { centre, radius, .. } => vec![
                (centre.0 - radius, centre.1 - radius),
                (centre.0 + radius, centre.1 + radius),
            ],
            Shape::Arrow { from, to, .. } | Shape::Line { from, to, .. } => vec![*from, *to],
            Shape::Dot { at, .. } | Shape::Label { at, .. } => vec![*at],
        }
    }
}

#[derive(Clone, Debug, Default)]
pub struct Map {
    pub title: String,
    pub shapes: Vec<Shape>,
    /// What the colours mean, drawn under the map in two columns.
    pub legend: Vec<(String, RGBAColor)>,
}

/// The map's pixel width; its height follows from the extent at equal scale.
pub const MAP_WIDTH: u32 = 900;

fn circle(centre: (f64, f64), radius: f64) -> Vec<(f64, f64)> {
    (0..48)
        .map(|k| {
            let a = k as f64 / 48.0 * std::f64::consts::TAU;
            (centre.0 + radius * a.cos(), centre.1 + radius * a.sin())
        })
        .collect()
}

fn closed(mut points: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    if let Some(&first) = points.first() {
        points.push(first);
    }
    points
}

const LEGEND_ROW: u32 = 22;

fn legend_height(entries: usize) -> u32 {
    if entries == 0 {
        0
    } else {
        entries.div_ceil(2) as u32 * LEGEND_ROW + 12
    }
}

/// The pixel size `map` draws at for a map of this extent (metres) and legend.
pub fn map_size(span_x: f64, span_y: f64, legend_entries: usize) -> (u32, u32) {
    let plot_w = f64::from(MAP_WIDTH - 2 * 16 - 56);
    let ratio = if span_x > 0.0 { span_y / span_x } else { 1.0 };
    let h = ((plot_w * ratio) as u32).clamp(200, 1400) + 2 * 16 + 48 + 40;
    (MAP_WIDTH, h + legend_height(legend_entries))
}

pub fn map(path: &Path, map: &Map) -> Result<(u32, u32)> {
    let pts: Vec<(f64, f64)> = map
        .shapes
        .iter()
        .flat_map(Shape::extent)
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(PlotError::Empty {
            what: map.title.clone(),
        });
    }
    let fold = |f: fn(&(f64, f64)) -> f64| {
        pts.iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            })
    };
    let ((x0, x1), (y0, y1)) = (fold(|p| p.0), fold(|p| p.1));
    let pad = 0.06 * (x1 - x0).max(y1 - y0).max(0.1);
    let (x0, x1, y0, y1) = (x0 - pad, x1 + pad, y0 - pad, y1 + pad);
    let size = map_size(x1 - x0, y1 - y0, map.legend.len());
    let err = |e: &dyn std::fmt::Display| PlotError::draw(path, e);
    let root = open(path, size)?;
    let (upper, lower) = root.split_vertically(size.1 - legend_height(map.legend.len()));
    let mut ctx = ChartBuilder::on(&upper)
        .caption(&map.title, (FONT, 24))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(56)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(&e))?;
    ctx.configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .light_line_style(BLACK.mix(0.04))
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| err(&e))?;
    let head = 0.025 * (x1 - x0).max(y1 - y0);
    for shape in &map.shapes {
        match shape {
            Shape::Polygon {
                points,
                fill,
                stroke,
            } => outline(&mut ctx, points.clone(), *fill, *stroke).map_err(|e| err(&e))?,
            Shape::Disc {
                centre,
                radius,
                fill,
                stroke,
            } => {
                outline(&mut ctx, circle(*centre, *radius), *fill, *stroke).map_err(|e| err(&e))?
            }
            Shape::Arrow { from, to, colour } => {
                let (dx, dy) = (to.0 - from.0, to.1 - from.1);
                let len = dx.hypot(dy).max(1e-9);
                let (ux, uy) = (dx / len, dy / len);
                let side = |s: f64| {
                    (
                        to.0 - head * ux + s * 0.5 * head * uy,
                        to.1 - head * uy - s * 0.5 * head * ux,
                    )
                };
                let style = colour.stroke_width(3);
                ctx.draw_series(std::iter::once(PathElement::new(vec![*from, *to], style)))
                    .map_err(|e| err(&e))?;
                ctx.draw_series(std::iter::once(Polygon::new(
                    vec![*to, side(1.0), side(-1.0)],
                    colour.filled(),
                )))
                .map_err(|e| err(&e))?;
            }
            Shape::Line { from, to, colour } => {
                ctx.draw_series(std::iter::once(PathElement::new(
                    vec![*from, *to],
                    colour.stroke_width(5),
                )))
                .map_err(|e| err(&e))?;
            }
            Shape::Dot { at, pixels, colour } => {
                ctx.draw_series(std::iter::once(Circle::new(*at, *pixels, colour.filled())))
                    .map_err(|e| err(&e))?;
            }
            Shape::Label { at, text, colour } => {
                ctx.draw_series(std::iter::once(Text::new(
                    text.clone(),
                    *at,
                    (FONT, 15).into_font().color(colour),
                )))
                .map_err(|e| err(&e))?;
            }
        }
    }
    let column = (MAP_WIDTH as i32 - 88) / 2;
    for (i, (text, colour)) in map.legend.iter().enumerate() {
        let x = 72 + column * (i % 2) as i32;
        let y = 8 + (LEGEND_ROW as i32) * (i / 2) as i32;
        lower
            .draw(&Rectangle::new([(x, y), (x + 16, y + 14)], colour.filled()))
            .map_err(|e| err(&e))?;
        lower
            .draw(&Text::new(
                text.clone(),
                (x + 22, y - 1),
                (FONT, 15).into_font().color(&BLACK),
            ))
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(size)
}

fn outline<DB: DrawingBackend>(
    ctx: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    points: Vec<(f64, f64)>,
    fill: Option<RGBAColor>,
    stroke: Option<RGBAColor>,
) -> std::result::Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    if let Some(f) = fill {
        ctx.draw_series(std::iter::once(Polygon::new(points.clone(), f.filled())))?;
    }
    if let Some(s) = stroke {
        ctx.draw_series(std::iter::once(PathElement::new(
            closed(points),
            s.stroke_width(2),
        )))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_is_a_png_of_the_size_it_reports_at_equal_scale() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("map.png");
        let m = Map {
            title: "scene".into(),
            shapes: vec![
                Shape::Polygon {
                    points: vec![(-0.6, -0.4), (0.6, -0.4), (0.6, 0.4), (-0.6, 0.4)],
                    fill: Some(BLUE.mix(0.2)),
                    stroke: Some(BLACK.mix(1.0)),
                },
                Shape::Disc {
                    centre: (0.1, 0.0),
                    radius: 0.05,
                    fill: None,
                    stroke: Some(RED.mix(1.0)),
                },
                Shape::Arrow {
                    from: (-1.0, 0.0),
                    to: (-0.7, 0.0),
                    colour: GREEN.mix(1.0),
                },
                Shape::Label {
                    at: (-1.0, 0.05),
                    text: "1".into(),
                    colour: BLACK.mix(1.0),
                },
            ],
            legend: vec![("table".into(), BLUE.mix(0.2))],
        };
        let size = map(&path, &m).unwrap();
        assert_eq!(crate::tests::png_size(&path), size);
        // 1.7 m wide, 0.8 m deep (plus padding): wider than tall.
        assert!(size.0 > size.1, "{size:?}");
        assert!(map(&path, &Map::default()).is_err());
    }
}
