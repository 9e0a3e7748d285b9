//! PNG plots of runs: one run in six panels (depth against reference, depth error with the
//! settling band, pitch and pitch command, stern plane with its limit, the adaptive moment
//! ΦᵀΘ̂, and the change of each Θ̂ term), or several laws on one scenario overlaid. Text is
//! drawn with the bundled DejaVu Sans (registered with plotters' ab_glyph backend), so plots
//! render on machines without system fonts. Owns the drawing only; the page, panel and line
//! types are shared with the demo's plot (`crate::demo`).

use super::{SimRun, law_name};
use depthhold::control::{N_PHI, Target};
use depthhold::params::table::PHI_TERMS;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use std::path::Path;
use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";
const WIDTH: u32 = 1400;
const PANEL_HEIGHT: u32 = 300;
const TITLE_HEIGHT: u32 = 60;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("plot {path}: {message}")]
    Draw { path: String, message: String },
    #[error("nothing to plot")]
    Empty,
}

/// Register the bundled font (once per process).
pub(crate) fn register_font_once() -> Result<(), PlotError> {
    static ONCE: Once = Once::new();
    let mut result = Ok(());
    ONCE.call_once(|| {
        if register_font(FAMILY, FontStyle::Normal, FONT).is_err() {
            result = Err(PlotError::Draw {
                path: "<font>".into(),
                message: "the bundled DejaVu Sans font does not parse".into(),
            });
        }
    });
    result
}

/// A line on a panel.
pub(crate) struct Line<'a> {
    pub label: String,
    pub color: RGBColor,
    pub width: u32,
    pub dashed: bool,
    pub points: &'a [(f64, f64)],
}

/// A line of `width` pixels, solid or dashed, labelled in the legend unless `label` is empty.
pub(crate) fn line<'a>(
    label: &str,
    color: RGBColor,
    width: u32,
    dashed: bool,
    points: &'a [(f64, f64)],
) -> Line<'a> {
    Line {
        label: label.to_string(),
        color,
        width,
        dashed,
        points,
    }
}

/// A panel: its title, y-axis label, lines and whether depth points down the page.
pub(crate) struct Panel<'a> {
    pub title: String,
    pub y_desc: &'a str,
    pub lines: Vec<Line<'a>>,
    pub depth_axis: bool,
    /// The horizontal axis when it is not time: its description and range.
    pub x: Option<(&'a str, f64, f64)>,
}

pub(crate) const BLUE_: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE: RGBColor = RGBColor(230, 115, 0);
pub(crate) const GREEN_: RGBColor = RGBColor(44, 160, 44);
/// The seafloor's line (brown: never one of a law's colours).
const SEAFLOOR: RGBColor = RGBColor(140, 86, 45);
pub(crate) const RED_: RGBColor = RGBColor(214, 39, 40);
pub(crate) const GREY: RGBColor = RGBColor(120, 120, 120);
const PALETTE: [RGBColor; 8] = [
    BLUE_,
    ORANGE,
    GREEN_,
    RED_,
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

pub(crate) fn law_color(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn draw_err(path: &Path) -> impl Fn(String) -> PlotError + '_ {
    move |message| PlotError::Draw {
        path: path.display().to_string(),
        message,
    }
}

fn y_range(lines: &[Line<'_>], t0: f64, t1: f64) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for l in lines {
        for &(t, y) in l.points {
            if y.is_finite() && t >= t0 && t <= t1 {
                lo = lo.min(y);
                hi = hi.max(y);
            }
        }
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let span = (hi - lo).max(1e-3);
    (lo - 0.08 * span, hi + 0.08 * span)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &Panel<'_>,
    t0: f64,
    t1: f64,
) -> Result<(), String> {
    let (x_desc, t0, t1) = panel.x.unwrap_or(("time (s)", t0, t1));
    let (lo, hi) = y_range(&panel.lines, t0, t1);
    let (y0, y1) = if panel.depth_axis { (hi, lo) } else { (lo, hi) };
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FAMILY, 18))
        .margin_left(10)
        .margin_right(20)
        .margin_top(5)
        .x_label_area_size(38)
        .y_label_area_size(75)
        .build_cartesian_2d(t0..t1, y0..y1)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(panel.y_desc)
        .label_style((FAMILY, 14))
        .axis_desc_style((FAMILY, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(|e| e.to_string())?;
    let (columns, rows) = chart.plotting_area().dim_in_pixel();
    let pixel_y = (y1 - y0) / f64::from(rows.max(1));
    for line in &panel.lines {
        let style = ShapeStyle::from(&line.color).stroke_width(line.width);
        let color = line.color;
        let width = line.width;
        let points = thin(line.points, t0, t1, f64::from(columns.max(1)));
        let anno = if line.dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 8, 6, style))
                .map_err(|e| e.to_string())?
        } else {
            // A solid line `width` pixels thick as that many one-pixel lines a pixel apart
            // vertically (a steep stretch stays a pixel wide): plotters draws a thick line as a
            // polygon with mitred joins, whose spikes at a noisy record's sharp turns run out
            // of the chart (and cost most of the drawing). Dashed lines are smooth references
            // and keep plotters' own.
            let thin_style = ShapeStyle::from(&line.color).stroke_width(1);
            for k in 1..width {
                let dy = f64::from(k) * pixel_y;
                chart
                    .draw_series(LineSeries::new(
                        points.iter().map(|&(x, y)| (x, y + dy)),
                        thin_style,
                    ))
                    .map_err(|e| e.to_string())?;
            }
            chart
                .draw_series(LineSeries::new(points, thin_style))
                .map_err(|e| e.to_string())?
        };
        if !line.label.is_empty() {
            anno.label(line.label.clone()).legend(move |(x, y)| {
                PathElement::new(
                    vec![(x, y), (x + 24, y)],
                    ShapeStyle::from(&color).stroke_width(width.max(2)),
                )
            });
        }
    }
    if panel.lines.iter().any(|l| !l.label.is_empty()) {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FAMILY, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// The points of a line as a chart `columns` pixels wide over `t0..t1` draws them: a run of
/// consecutive points in one pixel column becomes its first, lowest, highest and last point,
/// in the order they came, which covers the same pixels as the whole run (a 600 s record at
/// 50 Hz is 30 000 points on 1 300 columns; a thick line is a polygon per segment). Points
/// whose value (y) is not finite are left out.
fn thin(points: &[(f64, f64)], t0: f64, t1: f64, columns: f64) -> Vec<(f64, f64)> {
    let scale = columns / (t1 - t0).max(1e-9);
    let column = |x: f64| ((x - t0) * scale).floor();
    let mut out = Vec::with_capacity(points.len().min(4 * columns as usize + 4));
    let finite: Vec<usize> = (0..points.len())
        .filter(|&i| points[i].1.is_finite())
        .collect();
    let mut start = 0;
    while start < finite.len() {
        let col = column(points[finite[start]].0);
        let mut end = start + 1;
        while end < finite.len() && column(points[finite[end]].0) == col {
            end += 1;
        }
        let run = &finite[start..end];
        let by_y = |a: &&usize, b: &&usize| points[**a].1.total_cmp(&points[**b].1);
        let lo = *run.iter().min_by(by_y).unwrap_or(&run[0]);
        let hi = *run.iter().max_by(by_y).unwrap_or(&run[0]);
        let mut keep = [run[0], lo.min(hi), lo.max(hi), run[run.len() - 1]];
        keep.sort_unstable();
        let mut last = None;
        for i in keep {
            if last != Some(i) {
                out.push(points[i]);
                last = Some(i);
            }
        }
        start = end;
    }
    out
}

fn series(run: &SimRun, f: impl Fn(&super::Row) -> f64) -> Vec<(f64, f64)> {
    run.rows.iter().map(|r| (r.t, f(r))).collect()
}

fn constant(run: &SimRun, v: f64) -> Vec<(f64, f64)> {
    let t1 = run.rows.last().map_or(0.0, |r| r.t);
    vec![(0.0, v), (t1, v)]
}

fn title_of(run: &SimRun) -> String {
    let m = &run.metrics;
    let settle = m
        .settle_s
        .map_or("never".to_string(), |s| format!("{s:.1} s"));
    let overshoot = m
        .overshoot_pct
        .map_or("n/a".to_string(), |o| format!("{o:.1} %"));
    format!(
        "{} — {} (seed {}): RMS {:.1} cm from {:.0} s, overshoot {overshoot}, settle {settle}, fins saturated {:.0} %{}",
        run.scenario,
        law_name(run.law),
        run.seed,
        100.0 * m.rms_m,
        run.score_from_s,
        m.fin_sat_pct,
        if m.diverged { ", DIVERGED" } else { "" }
    )
}

pub(crate) fn draw_page(
    path: &Path,
    title: &str,
    subtitle: &str,
    panels: &[Panel<'_>],
    t1: f64,
) -> Result<(), PlotError> {
    register_font_once()?;
    let fail = draw_err(path);
    let height = TITLE_HEIGHT + PANEL_HEIGHT * panels.len() as u32;
    // White RGB rows: the title's, then each panel's, drawn on a backend of their own so that
    // the panels draw on two threads at once.
    let row_bytes = 3 * WIDTH as usize;
    let mut pixels = vec![255u8; row_bytes * height as usize];
    let (head_px, body_px) = pixels.split_at_mut(row_bytes * TITLE_HEIGHT as usize);
    {
        let head = BitMapBackend::with_buffer(head_px, (WIDTH, TITLE_HEIGHT)).into_drawing_area();
        head.draw(&Text::new(
            title.to_string(),
            (20, 8),
            (FAMILY, 22).into_font().color(&BLACK),
        ))
        .map_err(|e| fail(e.to_string()))?;
        head.draw(&Text::new(
            subtitle.to_string(),
            (20, 36),
            (FAMILY, 15).into_font().color(&GREY),
        ))
        .map_err(|e| fail(e.to_string()))?;
        head.present().map_err(|e| fail(e.to_string()))?;
    }
    // Every other panel to each thread (the busy panels, noisy records, are the lower ones).
    let (mut even, mut odd): (Vec<_>, Vec<_>) = body_px
        .chunks_mut(row_bytes * PANEL_HEIGHT as usize)
        .zip(panels)
        .enumerate()
        .partition(|(i, _)| i % 2 == 0);
    let draw = |jobs: &mut [(usize, (&mut [u8], &Panel<'_>))]| -> Result<(), String> {
        for (_, (px, panel)) in jobs {
            let area = BitMapBackend::with_buffer(px, (WIDTH, PANEL_HEIGHT)).into_drawing_area();
            draw_panel(&area, panel, 0.0, t1.max(1e-3))?;
            area.present().map_err(|e| e.to_string())?;
        }
        Ok(())
    };
    let (a, b) = std::thread::scope(|s| {
        let later = s.spawn(|| draw(&mut odd));
        (draw(&mut even), later.join())
    });
    a.map_err(&fail)?;
    b.map_err(|_| fail("a panel's drawing failed".into()))?
        .map_err(&fail)?;
    write_png(path, &pixels, WIDTH, height).map_err(fail)
}

/// `pixels` (RGB rows) as a PNG file, fast compression with the filter chosen per row (what
/// plotters' own file backend writes).
fn write_png(path: &Path, pixels: &[u8], width: u32, height: u32) -> Result<(), String> {
    use image::ImageEncoder as _;
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    let file = std::fs::File::create(path).map_err(|e| e.to_string())?;
    let mut out = std::io::BufWriter::new(file);
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive)
        .write_image(pixels, width, height, image::ColorType::Rgb8)
        .map_err(|e| e.to_string())?;
    std::io::Write::flush(&mut out).map_err(|e| e.to_string())
}

fn subtitle_of(run: &SimRun) -> String {
    if let Some(alt) = run.hold_alt {
        return format!(
            "altitude hold: {alt} m above the seafloor (DH_MODE 1, from the downward rangefinder); stern-plane limit ±{:.0}°; error e = true depth − (true seafloor − DH_ALT)",
            run.fin_max_rad.to_degrees()
        );
    }
    let kind = match &run.reference.target {
        Target::Hold { .. } => "hold",
        Target::Sine { .. } => "sine",
        Target::Ramp { .. } => "ramp",
        Target::Waypoints(_) => "waypoints",
    };
    format!(
        "reference: {} ({kind}); stern-plane limit ±{:.0}°; error e = true depth − trajectory; laws fed by the daemon's estimator",
        run.reference,
        run.fin_max_rad.to_degrees()
    )
}

/// The true seafloor under the vehicle over a run (empty without a bathymetry).
fn seafloor_of(run: &SimRun) -> Vec<(f64, f64)> {
    run.rows
        .iter()
        .filter(|r| r.seafloor.is_finite())
        .map(|r| (r.t, r.seafloor))
        .collect()
}

/// The six-panel plot of one run.
pub fn plot_run(run: &SimRun, path: &Path) -> Result<(), PlotError> {
    if run.rows.is_empty() {
        return Err(PlotError::Empty);
    }
    let t1 = run.rows.last().map_or(0.0, |r| r.t);
    let deg = f64::to_degrees;
    let band = run.metrics.settle_band_m;
    let band_hi = constant(run, band);
    let band_lo = constant(run, -band);
    let lim_hi = constant(run, deg(run.fin_max_rad));
    let lim_lo = constant(run, -deg(run.fin_max_rad));
    let first = run.rows[0].theta_hat;
    // The Θ̂ terms that moved, largest change first (at most six, for a legible legend).
    let mut change = [0.0_f64; N_PHI];
    for r in &run.rows {
        for (c, (th, th0)) in change.iter_mut().zip(r.theta_hat.iter().zip(&first)) {
            *c = c.max((th - th0).abs());
        }
    }
    let mut moved: Vec<(usize, f64)> = change
        .into_iter()
        .enumerate()
        .filter(|(_, c)| *c > 1e-9)
        .collect();
    moved.sort_by(|a, b| b.1.total_cmp(&a.1));
    moved.truncate(6);
    // Every line in one pass over the record (one pass a line read it 15 times: 9 MB for a
    // 600 s run at 50 Hz).
    let n = run.rows.len();
    let mut lines: [Vec<(f64, f64)>; 9] = std::array::from_fn(|_| Vec::with_capacity(n));
    let mut theta_hat: Vec<(usize, Vec<(f64, f64)>)> = moved
        .iter()
        .map(|&(i, _)| (i, Vec::with_capacity(n)))
        .collect();
    for r in &run.rows {
        let values = [
            r.z,
            r.z_d,
            r.z_target,
            r.error(),
            deg(r.theta),
            deg(r.theta_d),
            deg(r.stern),
            deg(r.stern_cmd),
            r.adaptive_moment,
        ];
        for (line, v) in lines.iter_mut().zip(values) {
            line.push((r.t, v));
        }
        for (i, pts) in &mut theta_hat {
            pts.push((r.t, r.theta_hat[*i] - first[*i]));
        }
    }
    let [
        z,
        z_d,
        z_target,
        err,
        theta,
        theta_d,
        stern,
        stern_cmd,
        moment,
    ] = lines;

    let seafloor = seafloor_of(run);
    let mut depth_lines = vec![line("true depth z", BLUE_, 2, false, &z)];
    if !seafloor.is_empty() {
        depth_lines.push(line("seafloor", SEAFLOOR, 2, false, &seafloor));
    }
    let shaped = run.rows.iter().any(|r| (r.z_d - r.z_target).abs() > 1e-6);
    if shaped {
        depth_lines.push(line("reference z_d (shaped)", ORANGE, 2, true, &z_d));
        depth_lines.push(line("trajectory", GREY, 1, false, &z_target));
    } else {
        depth_lines.push(line("reference z_d", ORANGE, 2, true, &z_d));
    }
    let panels = vec![
        Panel {
            title: "Depth (down is deeper)".into(),
            y_desc: "depth (m)",
            lines: depth_lines,
            depth_axis: true,
            x: None,
        },
        Panel {
            title: format!(
                "Depth error e = z − trajectory, settling band ±{:.0} cm",
                100.0 * band
            ),
            y_desc: "error (m)",
            lines: vec![
                line("e", RED_, 2, false, &err),
                line("settling band", GREY, 1, true, &band_hi),
                line("", GREY, 1, true, &band_lo),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Pitch (nose up positive)".into(),
            y_desc: "pitch (deg)",
            lines: vec![
                line("pitch θ", BLUE_, 2, false, &theta),
                line("pitch command θ_d", ORANGE, 1, false, &theta_d),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Stern plane (δs > 0 noses down)".into(),
            y_desc: "stern plane (deg)",
            lines: vec![
                line("command", ORANGE, 1, false, &stern_cmd),
                line("actual δs", BLUE_, 2, false, &stern),
                line("limit", RED_, 1, true, &lim_hi),
                line("", RED_, 1, true, &lim_lo),
            ],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Adaptive moment ΦᵀΘ̂ (what the adaptation attributes to the modelled terms)"
                .into(),
            y_desc: "moment (N m)",
            lines: vec![line("ΦᵀΘ̂", GREEN_, 2, false, &moment)],
            depth_axis: false,
            x: None,
        },
        Panel {
            title: if theta_hat.is_empty() {
                "Θ̂ − Θ̂(0): no term moved (no adaptation in this law)".into()
            } else {
                "Θ̂ − Θ̂(0), the terms that moved most (SI units of each term of (36))".into()
            },
            y_desc: "change of Θ̂",
            lines: theta_hat
                .iter()
                .enumerate()
                .map(|(k, (i, pts))| line(PHI_TERMS[*i], law_color(k), 2, false, pts))
                .collect(),
            depth_axis: false,
            x: None,
        },
    ];
    draw_page(path, &title_of(run), &subtitle_of(run), &panels, t1)
}

/// Several runs of one scenario (e.g. the three laws) overlaid: depth, error, pitch, stern.
pub fn plot_compare(runs: &[SimRun], path: &Path) -> Result<(), PlotError> {
    let Some(first) = runs.first() else {
        return Err(PlotError::Empty);
    };
    let t1 = runs
        .iter()
        .filter_map(|r| r.rows.last().map(|x| x.t))
        .fold(0.0, f64::max);
    let deg = f64::to_degrees;
    let z: Vec<_> = runs.iter().map(|r| series(r, |x| x.z)).collect();
    let e: Vec<_> = runs.iter().map(|r| series(r, |x| x.error())).collect();
    let th: Vec<_> = runs.iter().map(|r| series(r, |x| deg(x.theta))).collect();
    let st: Vec<_> = runs.iter().map(|r| series(r, |x| deg(x.stern))).collect();
    let target = series(first, |x| x.z_target);
    let lim_hi = constant(first, deg(first.fin_max_rad));
    let lim_lo = constant(first, -deg(first.fin_max_rad));
    let seafloor = seafloor_of(first);
    let mut depth = lines_of(runs, &z, true);
    depth.push(Line {
        label: "trajectory".into(),
        color: GREY,
        width: 1,
        dashed: true,
        points: &target,
    });
    if !seafloor.is_empty() {
        depth.push(Line {
            label: "seafloor".into(),
            color: SEAFLOOR,
            width: 2,
            dashed: false,
            points: &seafloor,
        });
    }
    let mut stern = lines_of(runs, &st, false);
    stern.push(Line {
        label: "limit".into(),
        color: RED_,
        width: 1,
        dashed: true,
        points: &lim_hi,
    });
    stern.push(Line {
        label: String::new(),
        color: RED_,
        width: 1,
        dashed: true,
        points: &lim_lo,
    });
    let panels = vec![
        Panel {
            title: "Depth (down is deeper)".into(),
            y_desc: "depth (m)",
            lines: depth,
            depth_axis: true,
            x: None,
        },
        Panel {
            title: "Depth error e = z − trajectory".into(),
            y_desc: "error (m)",
            lines: lines_of(runs, &e, false),
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Pitch (nose up positive)".into(),
            y_desc: "pitch (deg)",
            lines: lines_of(runs, &th, false),
            depth_axis: false,
            x: None,
        },
        Panel {
            title: "Stern plane, actual (δs > 0 noses down)".into(),
            y_desc: "stern plane (deg)",
            lines: stern,
            depth_axis: false,
            x: None,
        },
    ];
    let title = format!("{} — laws compared (seed {})", first.scenario, first.seed);
    draw_page(path, &title, &subtitle_of(first), &panels, t1)
}

/// One line per run, in the law colours; the first panel's legend carries the RMS.
fn lines_of<'a>(runs: &[SimRun], data: &'a [Vec<(f64, f64)>], with_metrics: bool) -> Vec<Line<'a>> {
    runs.iter()
        .zip(data)
        .enumerate()
        .map(|(i, (r, pts))| Line {
            label: if with_metrics {
                format!(
                    "{} (RMS {:.1} cm{})",
                    law_name(r.law),
                    100.0 * r.metrics.rms_m,
                    if r.metrics.diverged { ", diverged" } else { "" }
                )
            } else {
                law_name(r.law).into()
            },
            color: law_color(i),
            width: 2,
            dashed: false,
            points: pts,
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::thin;

    #[test]
    fn thinning_keeps_each_columns_extremes_in_order() {
        // 1 000 points of a sine over 10 columns: at most 4 per column, the extremes kept.
        let points: Vec<(f64, f64)> = (0..1000)
            .map(|i| {
                let x = f64::from(i) / 100.0;
                (x, (7.0 * x).sin())
            })
            .collect();
        let thinned = thin(&points, 0.0, 10.0, 10.0);
        assert!(thinned.len() <= 40, "{}", thinned.len());
        assert!(thinned.windows(2).all(|w| w[0].0 <= w[1].0), "in order");
        for col in 0..10 {
            let inside = |p: &&(f64, f64)| p.0.floor() as i32 == col;
            let all: Vec<f64> = points.iter().filter(inside).map(|p| p.1).collect();
            let kept: Vec<f64> = thinned.iter().filter(inside).map(|p| p.1).collect();
            let max = |v: &[f64]| v.iter().copied().fold(f64::MIN, f64::max);
            let min = |v: &[f64]| v.iter().copied().fold(f64::MAX, f64::min);
            assert_eq!(max(&all), max(&kept), "column {col}");
            assert_eq!(min(&all), min(&kept), "column {col}");
        }
        assert_eq!(thinned.first(), points.first());
        assert_eq!(thinned.last(), points.last());
    }

    #[test]
    fn thinning_drops_non_finite_values_and_keeps_a_sparse_line() {
        let points = [
            (0.0, 1.0),
            (0.5, f64::NAN),
            (3.0, 2.0),
            (9.0, f64::INFINITY),
            (9.5, 3.0),
        ];
        assert_eq!(
            thin(&points, 0.0, 10.0, 1000.0),
            vec![(0.0, 1.0), (3.0, 2.0), (9.5, 3.0)]
        );
    }
}
