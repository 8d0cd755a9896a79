//! An SVG plot of a [`Sweep`] (plotters, SVG backend only): `n_H`, the converter rating and the
//! loading of the three most loaded lines against the swept value, one panel each. Points at
//! which the PFC is held at a limit (target not met) are marked with a black cross, legend
//! entry [`HELD_LABEL`]. The lines of the loading panel are the 3 of highest peak loading over
//! the sweep, with the line most loaded at the first point in the third place when it is not
//! among them (the caption [`LOADING_CAPTION`] says so).

use std::path::Path;

use plotters::prelude::*;

use super::sweep::{Sweep, SweepQuantity};

/// Why a plot could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PlotError {
    /// No point of the sweep converged: nothing to draw.
    #[error("no point of the sweep converged: nothing to plot")]
    NoData,
    /// The drawing backend failed.
    #[error("drawing the plot failed: {0}")]
    Draw(String),
    /// The file could not be written.
    #[error("cannot write {}: {source}", crate::error::esc(&path.display().to_string()))]
    Io {
        /// The file.
        path: std::path::PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

fn draw_err<E: std::fmt::Display>(e: E) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Polylines of (x, y) points.
type Runs = Vec<Vec<(f64, f64)>>;

/// Runs of consecutive converged points of one series, as (x, y) lists (a failed point breaks a
/// line rather than being bridged).
fn runs(sweep: &Sweep, y: impl Fn(usize) -> Option<f64>) -> Runs {
    let mut out: Runs = vec![Vec::new()];
    for (k, p) in sweep.points.iter().enumerate() {
        match y(k).filter(|v| v.is_finite() && p.converged) {
            Some(v) => out.last_mut().map_or((), |r| r.push((p.value, v))),
            None if out.last().is_some_and(|r| !r.is_empty()) => out.push(Vec::new()),
            None => {}
        }
    }
    out.retain(|r| !r.is_empty());
    out
}

/// The caption of the loading panel, which says how its lines are chosen.
pub const LOADING_CAPTION: &str =
    "loading of the 3 lines of highest peak over the sweep (or 2 and the one most loaded at its start)";

/// The legend entry of the points held at a limit.
pub const HELD_LABEL: &str = "held at a limit";

/// The lines of the loading panel, as (line index, chosen as the most loaded at the start): the 3
/// of highest peak loading over the converged points; when the line most loaded at the first
/// converged point is not among them, it takes the third place, so that a line whose loading
/// only falls during the sweep is never left out.
fn most_loaded(sweep: &Sweep) -> Vec<(usize, bool)> {
    let loading = |l: usize, p: &super::SweepPoint| {
        p.loading_percent
            .get(l)
            .copied()
            .flatten()
            .filter(|x| x.is_finite())
    };
    let converged = || sweep.points.iter().filter(|p| p.converged);
    let mut peak: Vec<(usize, f64)> = (0..sweep.lines.len())
        .filter_map(|l| {
            converged()
                .filter_map(|p| loading(l, p))
                .max_by(f64::total_cmp)
                .map(|m| (l, m))
        })
        .collect();
    // Stable: equal peaks keep the case's line order.
    peak.sort_by(|a, b| b.1.total_cmp(&a.1));
    let mut chosen: Vec<(usize, bool)> = peak.iter().take(3).map(|&(l, _)| (l, false)).collect();
    let start = converged().next().and_then(|p| {
        (0..sweep.lines.len())
            .filter_map(|l| loading(l, p).map(|x| (l, x)))
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(l, _)| l)
    });
    if let Some(s) = start {
        if !chosen.iter().any(|&(l, _)| l == s) {
            chosen.truncate(2);
            chosen.push((s, true));
        }
    }
    chosen
}

/// Draws the points `marks` held at a limit as black crosses, with the legend entry
/// [`HELD_LABEL`].
fn draw_held<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    marks: Vec<(f64, f64)>,
) -> Result<(), PlotError> {
    chart
        .draw_series(marks.into_iter().map(|p| Cross::new(p, 5, BLACK.stroke_width(2))))
        .map_err(draw_err)?
        .label(HELD_LABEL)
        .legend(|(x, y)| Cross::new((x + 10, y), 5, BLACK.stroke_width(2)));
    Ok(())
}

/// The legend box of a panel: upper left, on a near-white background.
fn legend<'a, DB: DrawingBackend + 'a>(
    chart: &mut ChartContext<
        'a,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.9))
        .border_style(BLACK)
        .draw()
        .map_err(draw_err)
}

/// `(lo, hi)` of the values, widened when flat; `headroom` extra fraction on top.
fn range(values: impl Iterator<Item = f64>, headroom: f64) -> (f64, f64) {
    let (mut lo, mut hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if !(lo.is_finite() && hi.is_finite()) {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + hi.abs()) {
        let pad = 0.05 * hi.abs().max(1e-6);
        lo -= pad;
        hi += pad;
    }
    let span = hi - lo;
    (lo - 0.05 * span, hi + (0.05 + headroom) * span)
}

/// The plot as an SVG document.
///
/// ```
/// use hvdcflow::studies::{sweep, sweep_svg, SweepQuantity, SweepSpec};
/// let grid = hvdcflow::parse_case(include_str!("../../data/cigre_dcs3.toml"), "dcs3").unwrap();
/// let spec = SweepSpec { pfc: "SPDC-1".into(), quantity: SweepQuantity::PPu, from: 0.2, to: 0.8, steps: 13 };
/// let s = sweep(&grid, &spec, &hvdcflow::SolveOptions::default()).unwrap();
/// let svg = sweep_svg(&s).unwrap();
/// assert!(svg.starts_with("<svg") && svg.contains("loading (%)"));
/// ```
pub fn sweep_svg(sweep: &Sweep) -> Result<String, PlotError> {
    if !sweep.points.iter().any(|p| p.converged) {
        return Err(PlotError::NoData);
    }
    let xs = sweep.points.iter().filter(|p| p.converged).map(|p| p.value);
    let (x0, x1) = {
        let (lo, hi) = range(xs, 0.0);
        (lo, hi)
    };
    let x_label = match sweep.quantity {
        SweepQuantity::PPu => format!("target of {} (pu)", sweep.pfc),
        SweepQuantity::PMw => format!("target of {} (MW)", sweep.pfc),
        SweepQuantity::NH => format!("fixed n_H of {} (pu)", sweep.pfc),
        SweepQuantity::IKa => format!("current target of {} (kA per circuit)", sweep.pfc),
    };
    let chosen = most_loaded(sweep);
    // The converged points held at a limit (target not met), marked on every panel.
    let held: Vec<usize> = (0..sweep.points.len())
        .filter(|&k| sweep.points[k].converged && sweep.points[k].at_limit.is_some())
        .collect();

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 1050)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let title = format!("{}: sweep of {}", sweep.case, sweep.pfc);
        let root = root.titled(&title, ("sans-serif", 22)).map_err(draw_err)?;
        let panels = root.split_evenly((3, 1));
        type Getter<'a> = Box<dyn Fn(usize) -> Option<f64> + 'a>;
        let single: [(&str, &str, Getter, RGBColor); 2] = [
            (
                "n_H",
                "n_H (pu of V_input)",
                Box::new(|k| sweep.points[k].n_h),
                BLUE,
            ),
            (
                "converter rating",
                "converter |dV·I| (MW)",
                Box::new(|k| sweep.points[k].converter_mw),
                RED,
            ),
        ];
        for (panel, (caption, y_label, get, color)) in panels.iter().zip(single) {
            let series = runs(sweep, &get);
            let (y0, y1) = range(series.iter().flatten().map(|p| p.1), 0.0);
            let mut chart = ChartBuilder::on(panel)
                .caption(caption, ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(45)
                .y_label_area_size(80)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_desc(x_label.as_str())
                .y_desc(y_label)
                .draw()
                .map_err(draw_err)?;
            for r in series {
                chart
                    .draw_series(LineSeries::new(r, color.stroke_width(2)))
                    .map_err(draw_err)?;
            }
            let marks: Vec<(f64, f64)> = held
                .iter()
                .filter_map(|&k| {
                    get(k)
                        .filter(|y| y.is_finite())
                        .map(|y| (sweep.points[k].value, y))
                })
                .collect();
            if !marks.is_empty() {
                draw_held(&mut chart, marks)?;
                legend(&mut chart)?;
            }
        }
        // Loading of the most loaded lines, with a legend box in headroom above the data.
        let palette = [RGBColor(0, 114, 178), RGBColor(213, 94, 0), RGBColor(0, 158, 115)];
        let series: Vec<(String, Runs)> = chosen
            .iter()
            .map(|&(l, at_start)| {
                (
                    if at_start {
                        format!("{} (most loaded at the start)", sweep.lines[l])
                    } else {
                        sweep.lines[l].clone()
                    },
                    runs(sweep, |k| {
                        sweep.points[k].loading_percent.get(l).copied().flatten()
                    }),
                )
            })
            .collect();
        let (y0, y1) = range(
            series.iter().flat_map(|s| s.1.iter().flatten().map(|p| p.1)),
            0.45,
        );
        let mut chart = ChartBuilder::on(&panels[2])
            .caption(LOADING_CAPTION, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc(x_label.as_str())
            .y_desc("loading (%)")
            .draw()
            .map_err(draw_err)?;
        for (k, (id, runs)) in series.into_iter().enumerate() {
            let color = palette[k % palette.len()];
            // The second series is drawn wider, under the third: lines with equal loading (two
            // lines in series carry one current) stay both visible.
            let width = if k == 1 { 5 } else { 2 };
            let mut first = true;
            for r in runs {
                let s = chart
                    .draw_series(LineSeries::new(r, color.stroke_width(width)))
                    .map_err(draw_err)?;
                if first {
                    s.label(id.clone()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(width))
                    });
                    first = false;
                }
            }
        }
        let marks: Vec<(f64, f64)> = held
            .iter()
            .flat_map(|&k| {
                chosen.iter().filter_map(move |&(l, _)| {
                    let y = sweep.points[k].loading_percent.get(l).copied().flatten()?;
                    y.is_finite().then_some((sweep.points[k].value, y))
                })
            })
            .collect();
        if !marks.is_empty() {
            draw_held(&mut chart, marks)?;
        }
        legend(&mut chart)?;
        root.present().map_err(draw_err)?;
    }
    Ok(svg)
}

/// Writes [`sweep_svg`] to `path`.
pub fn plot_sweep_svg(sweep: &Sweep, path: &Path) -> Result<(), PlotError> {
    let svg = sweep_svg(sweep)?;
    std::fs::write(path, svg).map_err(|source| PlotError::Io {
        path: path.to_path_buf(),
        source,
    })
}
