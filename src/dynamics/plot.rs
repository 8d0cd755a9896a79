//! SVG plots of a [`Simulation`] (plotters, SVG backend): the paper's Figs. 9–13 — the controlled
//! line's power, the converters' powers and the DC voltages against time, axes with units.

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use crate::dynamics::Simulation;
use crate::studies::plot::PlotError;

/// One panel: a title, the y axis's label, and the columns it draws.
struct Panel<'a> {
    file: &'a str,
    title: String,
    y_label: &'a str,
    columns: Vec<String>,
    negate: bool,
}

const COLORS: [RGBColor; 6] = [
    BLUE,
    RED,
    RGBColor(0, 140, 0),
    MAGENTA,
    RGBColor(230, 140, 0),
    BLACK,
];

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// One SVG of the columns `columns` of `sim` against time (each negated when `negate`).
fn panel_svg(
    sim: &Simulation,
    title: &str,
    y_label: &str,
    columns: &[String],
    negate: bool,
) -> Result<String, PlotError> {
    let series: Vec<(String, Vec<(f64, f64)>)> = columns
        .iter()
        .filter_map(|c| {
            let ys = sim.column(c)?;
            let pts: Vec<(f64, f64)> = sim
                .t_s
                .iter()
                .zip(ys)
                .filter(|(_, y)| y.is_finite())
                .map(|(&t, y)| (t, if negate { -y } else { y }))
                .collect();
            // A negated column is named as what it shows: `−<column>`.
            Some((if negate { format!("−{c}") } else { c.clone() }, pts))
        })
        .filter(|(_, p)| !p.is_empty())
        .collect();
    if series.is_empty() {
        return Err(PlotError::NoData);
    }
    let t1 = sim.t_s.last().copied().unwrap_or(1.0).max(1e-9);
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (_, p) in &series {
        for &(_, y) in p {
            lo = lo.min(y);
            hi = hi.max(y);
        }
    }
    let pad = ((hi - lo) * 0.05).max(1e-6 * hi.abs().max(1.0));
    let (lo, hi) = (lo - pad, hi + pad);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(14)
            .x_label_area_size(45)
            .y_label_area_size(90)
            .build_cartesian_2d(0.0..t1, lo..hi)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("time (s)")
            .y_desc(y_label)
            .draw()
            .map_err(draw_err)?;
        for (k, (name, pts)) in series.into_iter().enumerate() {
            let color = COLORS[k % COLORS.len()];
            chart
                .draw_series(LineSeries::new(pts, color.stroke_width(2)))
                .map_err(draw_err)?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// Writes the simulation's plots into `dir` (created if needed) and returns their paths:
/// `pfc_line_power.svg` (each PFC's controlled line, power received at its measuring end, and the
/// PFC's reference), `converter_power.svg` (every converter bus), `dc_voltage.svg` (every
/// converter bus), `pfc_ratio.svg` (each PFC's n_H).
pub fn write_plots(sim: &Simulation, grid: &crate::Grid, dir: &Path) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let conv_buses: Vec<&str> = grid
        .buses()
        .iter()
        .filter(|b| {
            sim.column(&format!("{}.p_mw", b.id))
                .is_some_and(|c| c.iter().any(|p| p.abs() > 1e-9))
        })
        .map(|b| b.id.as_str())
        .collect();
    let mut panels = Vec::new();
    let mut line_cols = Vec::new();
    for p in grid.pfcs() {
        if let Some(c) = &p.control {
            if let Some(l) = grid.line_index(&c.line) {
                let (f, _) = grid.line_ends(l);
                let end = if grid.bus(f).id == c.at {
                    "p_from_mw"
                } else {
                    "p_to_mw"
                };
                line_cols.push(format!("{}.{end}", c.line));
            }
        }
    }
    if !line_cols.is_empty() {
        panels.push(Panel {
            file: "pfc_line_power.svg",
            title: "controlled line: power received at the PFC's measuring end".into(),
            y_label: "P (MW)",
            columns: line_cols,
            negate: true,
        });
    }
    panels.push(Panel {
        file: "converter_power.svg",
        title: "converter powers (into the DC grid)".into(),
        y_label: "P (MW)",
        columns: conv_buses.iter().map(|b| format!("{b}.p_mw")).collect(),
        negate: false,
    });
    panels.push(Panel {
        file: "dc_voltage.svg",
        title: "DC voltages at the converter buses".into(),
        y_label: "V (pu)",
        columns: conv_buses.iter().map(|b| format!("{b}.v_pu")).collect(),
        negate: false,
    });
    let ratios: Vec<String> = grid.pfcs().iter().map(|p| format!("{}.n_h", p.id)).collect();
    if !ratios.is_empty() {
        panels.push(Panel {
            file: "pfc_ratio.svg",
            title: "PFC transformation ratio".into(),
            y_label: "n_H (pu)",
            columns: ratios,
            negate: false,
        });
    }
    let mut written = Vec::new();
    for p in panels {
        let svg = panel_svg(sim, &p.title, p.y_label, &p.columns, p.negate)?;
        let path = dir.join(p.file);
        std::fs::write(&path, svg).map_err(|source| PlotError::Io {
            path: path.clone(),
            source,
        })?;
        written.push(path);
    }
    Ok(written)
}
