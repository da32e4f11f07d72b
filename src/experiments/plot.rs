//! The experiments' outputs: the plot of each experiment's signature and the files of a run.

use std::path::Path;

use sinew_model::Model;

use super::{ExperimentError, Outcome, Plot, Run, Summary};
use crate::output::{Export, export_motion};

pub(super) fn kick_plot(
    title: &str,
    runs: &[(&Run, &str)],
    model: &Model,
    foot: usize,
) -> Result<Plot, ExperimentError> {
    let talus = model
        .body_id(if foot == 0 { "talus_r" } else { "talus_l" })
        .ok_or_else(|| ExperimentError::Asset("no talus".into()))?;
    let mut series = Vec::new();
    for (r, name) in runs {
        let mut kin = sinew_model::Data::new(&r.result.model);
        let pts = r
            .result
            .frames
            .time
            .iter()
            .zip(&r.result.frames.q)
            .map(|(t, q)| {
                sinew_model::forward_kinematics(&r.result.model, &mut kin, q);
                (*t, kin.world_from_body[talus.index()].translation.y)
            })
            .collect();
        series.push(((*name).to_string(), pts));
    }
    Ok(Plot { title: title.into(), x_label: "time [s]".into(), y_label: "kicking ankle height [m]".into(), series })
}

pub(super) fn joint_plot(title: &str, r: &Run, coords: &[&str]) -> Result<Plot, ExperimentError> {
    let m = &r.result.model;
    let mut series = Vec::new();
    for name in coords {
        let c = m.coordinate_id(name).ok_or_else(|| ExperimentError::Asset(format!("no coordinate {name}")))?.index();
        let f = &r.result.first_frames;
        series.push((
            format!("{name} first pass [deg]"),
            f.time.iter().zip(&f.q).map(|(t, q)| (*t, q[c].to_degrees())).collect(),
        ));
        let f = &r.result.frames;
        series.push((
            format!("{name} transformed [deg]"),
            f.time.iter().zip(&f.q).map(|(t, q)| (*t, q[c].to_degrees())).collect(),
        ));
    }
    Ok(Plot { title: title.into(), x_label: "time [s]".into(), y_label: "angle [deg]".into(), series })
}

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Draws `plot` into a PNG at `path` (640 × 420).
///
/// # Errors
/// [`ExperimentError::Io`] when drawing or writing fails.
pub fn write_plot(plot: &Plot, path: &Path) -> Result<(), ExperimentError> {
    use plotters::prelude::*;
    let io =
        |e: &dyn std::fmt::Display| ExperimentError::Io { path: path.display().to_string(), message: e.to_string() };
    // Registering twice is harmless (the later one replaces the first).
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT).map_err(|_| io(&"invalid embedded font"))?;
    let root = BitMapBackend::new(path, (640, 420)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| io(&e))?;
    let pts = plot.series.iter().flat_map(|s| s.1.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
    }
    if !x0.is_finite() {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let pad = |a: f64, b: f64| if b - a > 0.0 { 0.05 * (b - a) } else { 0.5 };
    let (px, py) = (pad(x0, x1), pad(y0, y1));
    let mut chart = ChartBuilder::on(&root)
        .caption(&plot.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d((x0 - px)..(x1 + px), (y0 - py)..(y1 + py))
        .map_err(|e| io(&e))?;
    chart
        .configure_mesh()
        .x_desc(&plot.x_label)
        .y_desc(&plot.y_label)
        .label_style(("sans-serif", 13))
        .draw()
        .map_err(|e| io(&e))?;
    for (i, (name, points)) in plot.series.iter().enumerate() {
        let color = Palette99::pick(i).to_rgba();
        let style = ShapeStyle { color, filled: true, stroke_width: 2 };
        let s = if points.len() > 1 {
            chart.draw_series(LineSeries::new(points.iter().copied(), style)).map_err(|e| io(&e))?
        } else {
            chart.draw_series(points.iter().map(|&p| Circle::new(p, 5, style))).map_err(|e| io(&e))?
        };
        s.label(name.as_str()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], style));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(|e| io(&e))?;
    root.present().map_err(|e| io(&e))?;
    Ok(())
}

/// Writes an outcome into `dir`: per run the transformed motion (`LABEL.mot`, `LABEL.glb`,
/// `LABEL.json` in Sinew's motion format), `summary.json` (figures, claims, reports) and
/// `plot.png`. Returns the files written.
///
/// # Errors
/// [`ExperimentError::Io`].
pub fn write_outcome(outcome: &Outcome, dir: &Path) -> Result<Vec<std::path::PathBuf>, ExperimentError> {
    let io = |p: &Path, e: &dyn std::fmt::Display| ExperimentError::Io {
        path: p.display().to_string(),
        message: e.to_string(),
    };
    std::fs::create_dir_all(dir).map_err(|e| io(dir, &e))?;
    let mut written = Vec::new();
    for r in &outcome.runs {
        for ext in ["mot", "glb"] {
            let path = dir.join(format!("{}.{ext}", r.label));
            let export = Export {
                model: &r.result.model,
                motion: &r.result.motion,
                name: &r.label,
                rate: 60.0,
                provenance: None,
                rig: None,
            };
            export_motion(&path, &export).map_err(|e| io(&path, &e))?;
            written.push(path);
        }
    }
    let summary = Summary {
        experiment: outcome.experiment.name().to_string(),
        figures: outcome.figures.clone(),
        checks: outcome.checks.clone(),
        reports: outcome.runs.iter().map(|r| (r.label.clone(), r.result.report.clone())).collect(),
    };
    let path = dir.join("summary.json");
    let json = serde_json::to_string_pretty(&summary).map_err(|e| io(&path, &e))?;
    sinew_io::write_atomic(&path, (json + "\n").as_bytes()).map_err(|e| io(&path, &e))?;
    written.push(path);
    let png = dir.join("plot.png");
    write_plot(&outcome.plot, &png)?;
    written.push(png);
    Ok(written)
}
