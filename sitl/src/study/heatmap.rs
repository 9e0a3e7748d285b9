//! The trajectory-3 map's figure: for one preset and cruise speed, three heat maps over ω
//! (x, log) and A (y, log) — the RMS error of the linearised law, of the sin-law, and their
//! ratio — each cell coloured and labelled (RMS in cm; L looped, D diverged), with the
//! kinematic limit A ω = u0 sin θ_max drawn across. Owns the drawing only; the page style is
//! the simulator's (`crate::sim::plot`).

use super::paper::{LAWS, Preset};
use super::trajmap::{Cell, Grid, Verdict, pairs};
use crate::sim::law_name;
use crate::sim::plot::{PlotError, register_font_once};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

const FAMILY: &str = "sans-serif";
/// The RMS colour scale's ends (m).
const RMS_LO: f64 = 0.01;
const RMS_HI: f64 = 10.0;

/// Cell edges of a log-spaced axis: geometric midpoints, the ends mirrored.
fn edges(values: &[f64]) -> Vec<f64> {
    let n = values.len();
    if n == 1 {
        return vec![values[0] / 1.5, values[0] * 1.5];
    }
    let mid: Vec<f64> = values.windows(2).map(|w| (w[0] * w[1]).sqrt()).collect();
    let mut out = vec![values[0] * values[0] / mid[0]];
    out.extend(&mid);
    out.push(values[n - 1] * values[n - 1] / mid[n - 2]);
    out
}

fn mix(a: (f64, f64, f64), b: (f64, f64, f64), t: f64) -> RGBColor {
    let f = |x: f64, y: f64| (x + (y - x) * t.clamp(0.0, 1.0)).round() as u8;
    RGBColor(f(a.0, b.0), f(a.1, b.1), f(a.2, b.2))
}

/// Green (1 cm) through yellow to red (10 m), on a log scale.
fn rms_color(rms: f64) -> RGBColor {
    let t = (rms.max(RMS_LO).log10() - RMS_LO.log10()) / (RMS_HI.log10() - RMS_LO.log10());
    let (green, yellow, red) = (
        (40.0, 160.0, 70.0),
        (250.0, 220.0, 80.0),
        (200.0, 40.0, 40.0),
    );
    if t < 0.5 {
        mix(green, yellow, 2.0 * t)
    } else {
        mix(yellow, red, 2.0 * t - 1.0)
    }
}

/// Linearised / sin-law RMS: green where the sin-law is better, purple where worse, white
/// alike (log2 from −2 to +2).
fn ratio_color(ratio: f64) -> RGBColor {
    let t = (ratio.log2() / 2.0).clamp(-1.0, 1.0);
    let white = (250.0, 250.0, 250.0);
    if t >= 0.0 {
        mix(white, (30.0, 140.0, 60.0), t)
    } else {
        mix(white, (130.0, 60.0, 160.0), -t)
    }
}

fn label(c: &Cell) -> String {
    match c.verdict {
        Verdict::Looped => "L".into(),
        Verdict::Diverged => "D".into(),
        _ => {
            let cm = 100.0 * c.rms_m;
            if cm < 10.0 {
                format!("{cm:.1}")
            } else {
                format!("{cm:.0}")
            }
        }
    }
}

/// What a panel shows of one grid point (linearised, sin-law): colour and text.
type Shade = fn(&Cell, &Cell) -> (RGBColor, String);

/// Draw `preset` at `u0` from `cells` into `path` (PNG). `pitch_max_deg` sets the limit line.
pub fn plot(
    cells: &[Cell],
    grid: &Grid,
    preset: Preset,
    u0: f64,
    pitch_max_deg: f64,
    path: &Path,
) -> Result<(), PlotError> {
    register_font_once()?;
    let fail = |message: String| PlotError::Draw {
        path: path.display().to_string(),
        message,
    };
    let points: Vec<(Cell, Cell)> = pairs(cells)
        .into_iter()
        .filter(|(l, _)| l.case.preset == preset && l.case.u0 == u0)
        .collect();
    if points.is_empty() {
        return Err(PlotError::Empty);
    }
    let (xe, ye) = (edges(&grid.omegas), edges(&grid.amplitudes));
    let (x0, x1) = (xe[0], xe[xe.len() - 1]);
    let (y0, y1) = (ye[0], ye[ye.len() - 1]);
    let root = BitMapBackend::new(path, (1500, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let (head, body) = root.split_vertically(70);
    head.draw(&Text::new(
        format!(
            "Trajectory 3 mapped: z_d = 10 + A sin(ω t), u0 = {u0} m/s — {}",
            preset.key()
        ),
        (20, 10),
        (FAMILY, 22).into_font().color(&BLACK),
    ))
    .map_err(|e| fail(e.to_string()))?;
    head.draw(&Text::new(
        format!(
            "cell: RMS error (cm) against the sine from 30 s; L looped (|pitch| ≥ 85°), D diverged; \
             ratio panel: sin / lin only that law stable, × neither; black line: A ω = u0 sin θmax \
             (θmax {pitch_max_deg:.0}°)"
        ),
        (20, 42),
        (FAMILY, 15).into_font().color(&RGBColor(90, 90, 90)),
    ))
    .map_err(|e| fail(e.to_string()))?;
    let panels: [(String, Shade); 3] = [
        (format!("{} law", law_name(LAWS[0])), |lin, _| {
            (shade(lin), label(lin))
        }),
        (format!("{} law (sin-law)", law_name(LAWS[1])), |_, sin| {
            (shade(sin), label(sin))
        }),
        ("RMS ratio linearised / sin-law".into(), |lin, sin| {
            match (lin.verdict.stable(), sin.verdict.stable()) {
                (true, true) => {
                    let r = lin.rms_m / sin.rms_m;
                    (ratio_color(r), format!("{r:.2}"))
                }
                (false, true) => (RGBColor(30, 140, 60), "sin".into()),
                (true, false) => (RGBColor(130, 60, 160), "lin".into()),
                (false, false) => (RGBColor(60, 60, 60), "×".into()),
            }
        }),
    ];
    let limit: Vec<(f64, f64)> = (0..=100)
        .map(|k| x0 * (x1 / x0).powf(k as f64 / 100.0))
        .map(|w| (w, u0 * pitch_max_deg.to_radians().sin() / w))
        .filter(|p| (y0..=y1).contains(&p.1))
        .collect();
    for (area, (title, show)) in body.split_evenly((1, 3)).iter().zip(panels) {
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FAMILY, 18))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())
            .map_err(|e| fail(e.to_string()))?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(8)
            .y_labels(8)
            .x_label_formatter(&|v| short(*v))
            .y_label_formatter(&|v| short(*v))
            .x_desc("ω (rad/s)")
            .y_desc("A (m)")
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .draw()
            .map_err(|e| fail(e.to_string()))?;
        for (lin, sin) in &points {
            let i = grid.omegas.iter().position(|w| *w == lin.case.omega);
            let j = grid
                .amplitudes
                .iter()
                .position(|a| *a == lin.case.amplitude);
            let (Some(i), Some(j)) = (i, j) else { continue };
            let (color, text) = show(lin, sin);
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(xe[i], ye[j]), (xe[i + 1], ye[j + 1])],
                    color.filled(),
                )))
                .map_err(|e| fail(e.to_string()))?;
            let dark = color.0 as u32 + color.1 as u32 + color.2 as u32 <= 300;
            let ink = if dark { WHITE } else { BLACK };
            let centre = (lin.case.omega, lin.case.amplitude);
            chart
                .draw_series(std::iter::once(Text::new(
                    text,
                    centre,
                    (FAMILY, 11)
                        .into_font()
                        .color(&ink)
                        .pos(Pos::new(HPos::Center, VPos::Center)),
                )))
                .map_err(|e| fail(e.to_string()))?;
        }
        chart
            .draw_series(LineSeries::new(
                limit.iter().copied(),
                BLACK.stroke_width(2),
            ))
            .map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

/// A tick label: at most three significant digits, no trailing zeros.
fn short(v: f64) -> String {
    let text = format!("{v:.3}");
    let text = text.trim_end_matches('0').trim_end_matches('.');
    text.to_string()
}

fn shade(c: &Cell) -> RGBColor {
    match c.verdict {
        Verdict::Looped | Verdict::Diverged => RGBColor(40, 40, 40),
        _ => rms_color(c.rms_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_edges_bracket_every_value() {
        let v = [0.5, 1.0, 2.0, 8.0];
        let e = edges(&v);
        assert_eq!(e.len(), v.len() + 1);
        for (k, x) in v.iter().enumerate() {
            assert!(e[k] < *x && *x < e[k + 1], "{e:?}");
        }
        assert!((e[1] - 0.5f64.sqrt()).abs() < 1e-12);
        let one = edges(&[3.0]);
        assert!(one[0] < 3.0 && 3.0 < one[1]);
    }

    #[test]
    fn colours_run_from_good_to_bad() {
        assert_eq!(rms_color(0.001), rms_color(RMS_LO));
        assert!(rms_color(0.01).1 > rms_color(10.0).1, "green fades");
        assert_eq!(ratio_color(1.0), RGBColor(250, 250, 250));
        assert_ne!(ratio_color(4.0), ratio_color(0.25));
    }
}
