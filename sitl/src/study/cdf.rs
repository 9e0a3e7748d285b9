//! The Monte-Carlo study's figure: for one reference, the empirical CDF of each law's RMS
//! error and of its maximum error over the runs given (the report gives the feasible draws'), side by side on a log axis (1 mm to 10 m). Runs that
//! diverged sit at +∞: their share is where a law's curve stops short of 1. Owns the drawing
//! only; the page style (font, colours) is the simulator's (`crate::sim::plot`).

use super::montecarlo::{FAIL_RMS_M, LAWS, Outcome, Reference};
use crate::sim::law_name;
use crate::sim::plot::{GREY, PlotError, law_color, register_font_once};
use plotters::prelude::*;
use std::path::Path;

const FAMILY: &str = "sans-serif";
const X_MIN: f64 = 1e-3;
const X_MAX: f64 = 10.0;

/// What a panel shows of a run.
type Metric = fn(&Outcome) -> f64;

/// Sorted finite values and the share at or below each: the steps of an empirical CDF.
fn steps(mut values: Vec<f64>, total: usize) -> Vec<(f64, f64)> {
    values.retain(|v| v.is_finite());
    values.sort_by(f64::total_cmp);
    let mut points = Vec::with_capacity(2 * values.len() + 1);
    let mut y = 0.0;
    points.push((X_MIN, 0.0));
    for (k, v) in values.iter().enumerate() {
        let x = v.clamp(X_MIN, X_MAX);
        points.push((x, y));
        y = (k + 1) as f64 / total as f64;
        points.push((x, y));
    }
    points.push((X_MAX, y));
    points
}

/// Draw the two CDFs of `reference` from `outcomes` into `path` (PNG).
pub fn plot(outcomes: &[Outcome], reference: Reference, path: &Path) -> Result<(), PlotError> {
    register_font_once()?;
    let fail = |message: String| PlotError::Draw {
        path: path.display().to_string(),
        message,
    };
    let root = BitMapBackend::new(path, (1400, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(e.to_string()))?;
    let (head, body) = root.split_vertically(50);
    let runs = outcomes.iter().filter(|o| o.reference == reference).count() / LAWS.len();
    head.draw(&Text::new(
        format!(
            "Monte-Carlo, {} — {runs} feasible perturbed vehicles per law",
            reference.label()
        ),
        (20, 14),
        (FAMILY, 22).into_font().color(&BLACK),
    ))
    .map_err(|e| fail(e.to_string()))?;
    let panels = body.split_evenly((1, 2));
    let metrics: [(&str, Metric); 2] = [
        ("RMS error (m), from the scoring window's start", |o| {
            o.severity()
        }),
        ("maximum |error| (m)", |o| {
            if o.diverged {
                f64::INFINITY
            } else {
                o.max_abs_err_m
            }
        }),
    ];
    for (area, (title, metric)) in panels.iter().zip(metrics) {
        let mut chart = ChartBuilder::on(area)
            .caption(title, (FAMILY, 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((X_MIN..X_MAX).log_scale(), 0.0..1.0)
            .map_err(|e| fail(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("metres (log scale)")
            .y_desc("share of vehicles at or below")
            .label_style((FAMILY, 14))
            .axis_desc_style((FAMILY, 15))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(205, 205, 205))
            .draw()
            .map_err(|e| fail(e.to_string()))?;
        let limit = [(FAIL_RMS_M, 0.0), (FAIL_RMS_M, 1.0)];
        chart
            .draw_series(DashedLineSeries::new(limit, 6, 5, GREY.stroke_width(1)))
            .map_err(|e| fail(e.to_string()))?
            .label(format!("failure bound, RMS {FAIL_RMS_M} m"))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], GREY));
        for (i, law) in LAWS.into_iter().enumerate() {
            let values: Vec<f64> = outcomes
                .iter()
                .filter(|o| o.reference == reference && o.law == law)
                .map(metric)
                .collect();
            let total = values.len().max(1);
            let color = law_color(i);
            chart
                .draw_series(LineSeries::new(steps(values, total), color.stroke_width(2)))
                .map_err(|e| fail(e.to_string()))?
                .label(law_name(law))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .label_font((FAMILY, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(180, 180, 180))
            .draw()
            .map_err(|e| fail(e.to_string()))?;
    }
    root.present().map_err(|e| fail(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_steps_climb_to_the_finite_share() {
        let points = steps(vec![0.2, f64::INFINITY, 0.01, 0.05], 4);
        assert_eq!(points.first(), Some(&(X_MIN, 0.0)));
        assert_eq!(points.last(), Some(&(X_MAX, 0.75)));
        assert!(
            points
                .windows(2)
                .all(|w| w[1].0 >= w[0].0 && w[1].1 >= w[0].1)
        );
    }
}
