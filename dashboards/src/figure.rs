//! Time-series figures (PNG and SVG) with plotters: a figure is a column of panels, each panel a
//! set of named series over time.

use std::path::Path;

use crate::error::{Error, Result};
use plotters::coord::Shift;
use plotters::prelude::*;

/// One panel: title, y-axis label and `(name, points)` series.
#[derive(Debug)]
pub struct Panel<'a> {
    /// Its title.
    pub title: &'a str,
    /// Its y axis's label.
    pub y_label: &'a str,
    /// Each line: its name and its `(x, y)` points.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

const COLORS: [RGBColor; 4] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
];

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[Panel],
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(|e| Error::Plot(e.to_string()))?;
    let root = root
        .titled(title, ("sans-serif", 22))
        .map_err(|e| Error::Plot(e.to_string()))?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        let pts = panel.series.iter().flat_map(|(_, p)| p.iter());
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(x, y) in pts {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let pad = ((y1 - y0) * 0.08).max(1e-6);
        let mut chart = ChartBuilder::on(area)
            .caption(panel.title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(35)
            .y_label_area_size(60)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
            .map_err(|e| Error::Plot(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc(panel.y_label)
            .draw()
            .map_err(|e| Error::Plot(e.to_string()))?;
        for (k, (name, points)) in panel.series.iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(
                    points.iter().copied(),
                    color.stroke_width(2),
                ))
                .map_err(|e| Error::Plot(e.to_string()))?
                .label(name.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()
            .map_err(|e| Error::Plot(e.to_string()))?;
    }
    root.present().map_err(|e| Error::Plot(e.to_string()))?;
    Ok(())
}

/// The figures' one typeface, shipped: DejaVu Sans cut to Latin, Greek, punctuation, arrows and
/// mathematical operators (`fonts/README.md`), so that drawing text needs no system fonts.
const FONT: &[u8] = include_bytes!("../fonts/DejaVuSans-subset.ttf");

/// Registers [`FONT`] as the `sans-serif` the figures name, once per process.
fn register_font() -> Result<()> {
    static REGISTERED: std::sync::OnceLock<std::result::Result<(), String>> =
        std::sync::OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
                .map_err(|_| "the shipped font fonts/DejaVuSans-subset.ttf is invalid".to_owned())
        })
        .clone()
        .map_err(Error::Plot)
}

/// Write `stem.png` and `stem.svg`.
pub fn figure(stem: &Path, title: &str, panels: &[Panel]) -> Result<()> {
    register_font()?;
    let size = (1000, 360 * panels.len() as u32);
    let png = stem.with_extension("png");
    let svg = stem.with_extension("svg");
    fn named(path: &Path) -> impl FnOnce(Error) -> Error + '_ {
        move |e| Error::Plot(format!("writing {}: {e}", path.display()))
    }
    draw(
        &BitMapBackend::new(&png, size).into_drawing_area(),
        title,
        panels,
    )
    .map_err(named(&png))?;
    draw(
        &SVGBackend::new(&svg, size).into_drawing_area(),
        title,
        panels,
    )
    .map_err(named(&svg))?;
    Ok(())
}
