//! PNG plots of the benchmark figures.
//!
//! Drawn with `plotters`' bitmap backend into a memory buffer and written
//! with `image`, so nothing depends on the machine: no system fonts (text
//! uses DejaVu Sans, embedded by the `dejavu` crate and rendered by
//! `ab_glyph`), no font-config, no image encoder of plotters' own.
//!
//! A figure is a column of panels: [`Panel::Lines`] for distributions
//! (latency histograms on a logarithmic time axis) and [`Panel::Bars`] for a
//! few named figures (percentiles, real-time factors), on a logarithmic
//! axis so a 5 us median and a 500 us maximum are both readable, with the
//! value written above each bar.

use std::path::Path;
use std::sync::OnceLock;

use anyhow::{Context, Result, anyhow};
use hdrhistogram::Histogram;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

/// One named line or bar set.
#[derive(Debug, Clone)]
pub struct Series {
    /// Legend text.
    pub name: String,
    /// Points `(x, y)` of a line panel, in drawing order.
    pub points: Vec<(f64, f64)>,
}

/// One chart of a figure.
#[derive(Debug, Clone)]
pub enum Panel {
    /// Lines over a shared x axis (logarithmic when `log_x`).
    Lines {
        /// Panel title.
        title: String,
        /// X axis label.
        x_label: String,
        /// Y axis label.
        y_label: String,
        /// Logarithmic x axis (x values must then be positive).
        log_x: bool,
        /// The lines.
        series: Vec<Series>,
    },
    /// Grouped bars on a logarithmic y axis: one group per category, one
    /// bar per series (`values[i]` belongs to `categories[i]`).
    Bars {
        /// Panel title.
        title: String,
        /// Y axis label.
        y_label: String,
        /// Group names along the x axis.
        categories: Vec<String>,
        /// `(legend, one value per category)`.
        series: Vec<(String, Vec<f64>)>,
    },
}

/// Pixel height of one panel.
const PANEL_HEIGHT: u32 = 380;
/// Height of the figure's title strip.
const TITLE_HEIGHT: u32 = 40;
/// Font family name the embedded font is registered under (plotters'
/// `FontFamily::SansSerif` looks this name up).
const FAMILY: &str = "sans-serif";

/// Line and bar colours, distinguishable and print-friendly.
const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(255, 127, 14),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Registers the embedded font once per process.
fn ensure_font() -> Result<()> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        // One regular face serves every style: plotters falls back to
        // Normal for styles that are not registered.
        register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the embedded DejaVu Sans font did not parse".to_string())
    })
    .clone()
    .map_err(|e| anyhow!(e))
}

/// Draws `panels` under `title` into a PNG of `width` pixels at `path`.
pub fn write_png(path: &Path, title: &str, panels: &[Panel], width: u32) -> Result<()> {
    ensure_font()?;
    let height = TITLE_HEIGHT + PANEL_HEIGHT * panels.len().max(1) as u32;
    let mut buf = vec![0u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        let root = root
            .titled(title, (FAMILY, 22).into_font())
            .map_err(plot_err)?;
        let areas = root.split_evenly((panels.len().max(1), 1));
        for (panel, area) in panels.iter().zip(areas.iter()) {
            match panel {
                Panel::Lines {
                    title,
                    x_label,
                    y_label,
                    log_x,
                    series,
                } => draw_lines(area, title, x_label, y_label, *log_x, series)?,
                Panel::Bars {
                    title,
                    y_label,
                    categories,
                    series,
                } => draw_bars(area, title, y_label, categories, series)?,
            }
        }
        root.present().map_err(plot_err)?;
    }
    image::save_buffer(path, &buf, width, height, image::ExtendedColorType::Rgb8)
        .with_context(|| format!("writing {}", path.display()))
}

fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing the plot: {e}")
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, plotters::coord::Shift>;

fn draw_lines(
    area: &Area<'_>,
    title: &str,
    x_label: &str,
    y_label: &str,
    log_x: bool,
    series: &[Series],
) -> Result<()> {
    let xs = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.0))
        .filter(|x| x.is_finite() && (!log_x || *x > 0.0));
    let (mut x0, mut x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
        (a.min(x), b.max(x))
    });
    if !x0.is_finite() {
        (x0, x1) = (1.0, 10.0);
    }
    if x1 <= x0 {
        x1 = x0 * 2.0 + 1.0;
    }
    if log_x {
        // Whole decades: plotters labels a log axis only at powers of ten,
        // so a range inside one decade would have no labels at all.
        x0 = 10f64.powf(x0.log10().floor());
        x1 = 10f64.powf(x1.log10().ceil()).max(x0 * 10.0);
    }
    let y1 = series
        .iter()
        .flat_map(|s| s.points.iter().map(|p| p.1))
        .filter(|y| y.is_finite())
        .fold(0.0_f64, f64::max)
        .max(1e-9)
        * 1.1;
    let mut builder = ChartBuilder::on(area);
    builder
        .caption(title, (FAMILY, 17).into_font())
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64);
    // The two axis kinds are different types, hence two arms with the
    // same body.
    macro_rules! body {
        ($chart:expr) => {{
            let mut chart = $chart;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style((FAMILY, 13).into_font())
                .axis_desc_style((FAMILY, 14).into_font())
                .draw()
                .map_err(plot_err)?;
            for (i, s) in series.iter().enumerate() {
                let c = colour(i);
                let pts: Vec<(f64, f64)> = s
                    .points
                    .iter()
                    .copied()
                    .filter(|(x, y)| x.is_finite() && y.is_finite() && (!log_x || *x > 0.0))
                    .collect();
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(plot_err)?
                    .label(s.name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .label_font((FAMILY, 13).into_font())
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .draw()
                .map_err(plot_err)?;
        }};
    }
    if log_x {
        body!(
            builder
                .build_cartesian_2d((x0..x1).log_scale(), 0.0..y1)
                .map_err(plot_err)?
        );
    } else {
        body!(
            builder
                .build_cartesian_2d(x0..x1, 0.0..y1)
                .map_err(plot_err)?
        );
    }
    Ok(())
}

fn draw_bars(
    area: &Area<'_>,
    title: &str,
    y_label: &str,
    categories: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<()> {
    let n = categories.len().max(1);
    let positive = series
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .filter(|v| v.is_finite() && *v > 0.0);
    let (lo, hi) = positive.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() {
        (lo / 3.0, hi * 4.0)
    } else {
        (0.1, 10.0)
    };
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FAMILY, 17).into_font())
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(64)
        .build_cartesian_2d(-0.5..(n as f64 - 0.5), (lo..hi).log_scale())
        .map_err(plot_err)?;
    let names: Vec<String> = categories.to_vec();
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(2 * n + 1)
        .x_label_formatter(&|x: &f64| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_desc(y_label)
        .label_style((FAMILY, 13).into_font())
        .axis_desc_style((FAMILY, 14).into_font())
        .draw()
        .map_err(plot_err)?;
    let k = series.len().max(1) as f64;
    let group = 0.8;
    let w = group / k;
    for (j, (name, values)) in series.iter().enumerate() {
        let c = colour(j);
        let bars = values.iter().enumerate().take(n).map(|(i, &v)| {
            let x0 = i as f64 - group / 2.0 + j as f64 * w;
            let v = if v.is_finite() && v > lo { v } else { lo };
            Rectangle::new([(x0 + 0.01, lo), (x0 + w - 0.01, v)], c.filled())
        });
        chart
            .draw_series(bars)
            .map_err(plot_err)?
            .label(name.as_str())
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], c.filled()));
        let labels = values.iter().enumerate().take(n).map(|(i, &v)| {
            let x = i as f64 - group / 2.0 + (j as f64 + 0.1) * w;
            let y = if v.is_finite() && v > lo { v } else { lo };
            Text::new(short_number(v), (x, y * 1.25), (FAMILY, 12).into_font())
        });
        chart.draw_series(labels).map_err(plot_err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .label_font((FAMILY, 13).into_font())
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

/// A value with three significant digits, for bar labels.
fn short_number(v: f64) -> String {
    if !v.is_finite() {
        return "n/a".into();
    }
    let a = v.abs();
    if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    }
}

/// Log-spaced histogram of a nanosecond histogram as line points: x the
/// bin's geometric centre in microseconds, y the share of samples in the
/// bin in percent. `bins_per_decade` bins per factor of ten, from the
/// smallest to the largest recorded value; empty for an empty histogram.
pub fn latency_distribution(h: &Histogram<u64>, bins_per_decade: u32) -> Vec<(f64, f64)> {
    if h.is_empty() {
        return Vec::new();
    }
    let total = h.len() as f64;
    let lo = (h.min().max(1) as f64).log10();
    let hi = (h.max().max(1) as f64).log10() + 1e-9;
    let step = 1.0 / f64::from(bins_per_decade.max(1));
    let mut out = Vec::new();
    let mut e = (lo / step).floor() * step;
    while e < hi {
        let a = 10f64.powf(e);
        let b = 10f64.powf(e + step);
        // count_between is inclusive at both ends; bins are [a, b).
        let lo_ns = a.ceil() as u64;
        let hi_ns = (b.ceil() as u64).saturating_sub(1).max(lo_ns);
        let n = h.count_between(lo_ns, hi_ns) as f64;
        out.push(((a * b).sqrt() / 1000.0, 100.0 * n / total));
        e += step;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distribution_sums_to_about_all_samples() {
        let mut h = Histogram::<u64>::new_with_bounds(1, 10_000_000_000, 3).expect("bounds");
        for v in [900_u64, 1_000, 1_100, 5_000, 50_000, 50_000] {
            h.record(v).expect("in range");
        }
        let d = latency_distribution(&h, 10);
        let sum: f64 = d.iter().map(|p| p.1).sum();
        // Bins straddle hdrhistogram's equivalent-value ranges, so a value
        // can be counted in two neighbouring bins at most.
        assert!((100.0..=200.0).contains(&sum), "{sum}");
        assert!(d.first().is_some_and(|p| p.0 < 1.0) && d.last().is_some_and(|p| p.0 > 40.0));
    }

    #[test]
    fn writes_a_png_without_system_fonts() {
        let dir = std::env::temp_dir().join(format!("robochop-plots-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("t.png");
        let panels = [
            Panel::Lines {
                title: "lines".into(),
                x_label: "x".into(),
                y_label: "y".into(),
                log_x: true,
                series: vec![Series {
                    name: "a".into(),
                    points: vec![(1.0, 1.0), (10.0, 3.0), (100.0, 2.0)],
                }],
            },
            Panel::Bars {
                title: "bars".into(),
                y_label: "us".into(),
                categories: vec!["p50".into(), "max".into()],
                series: vec![("s".into(), vec![2.0, 300.0])],
            },
        ];
        write_png(&path, "test", &panels, 640).expect("plot");
        let bytes = std::fs::read(&path).expect("written");
        assert_eq!(&bytes[1..4], b"PNG");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
