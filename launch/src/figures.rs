//! Figures like the paper's Fig. 4–23, as SVG: for one run, the 3D trajectory against the
//! reference, the position errors, the rotor speeds, the FDD residuals against their
//! thresholds and the control torques, stacked in one file.

use std::path::Path;

use plotters::prelude::*;

use crate::timeseries::{COLUMNS, Timeseries, TimeseriesRow};

/// Why a figure could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw {path}: {message}")]
pub struct FigureError {
    path: String,
    message: String,
}

/// At most about this many points per curve: the series is cut into buckets and each bucket
/// keeps its minimum and maximum, so short transients (a fault's 50 ms residual spike) survive.
const MAX_POINTS: usize = 1500;
/// The time panels start here, after the take-off transient (the metrics' settle time).
const PLOT_FROM_S: f64 = 5.0;

/// Min/max decimation of one column against time.
fn envelope(rows: &[TimeseriesRow], c: usize) -> Vec<(f64, f64)> {
    let bucket = rows.len().div_ceil(MAX_POINTS / 2).max(1);
    let mut out = Vec::with_capacity(2 * rows.len() / bucket + 2);
    for chunk in rows.chunks(bucket) {
        let (mut lo, mut hi) = (0, 0);
        for (i, r) in chunk.iter().enumerate() {
            if r.0[c] < chunk[lo].0[c] {
                lo = i;
            }
            if r.0[c] > chunk[hi].0[c] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((chunk[a].t_s(), chunk[a].0[c]));
        if b != a {
            out.push((chunk[b].t_s(), chunk[b].0[c]));
        }
    }
    out
}

fn column(rows: &[TimeseriesRow], c: usize) -> impl Iterator<Item = f64> + '_ {
    rows.iter().map(move |r| r.0[c])
}

fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if !lo.is_finite() || !hi.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.05).max(1e-9);
    (lo - pad, hi + pad)
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

fn err<E: std::fmt::Display>(path: &Path) -> impl Fn(E) -> FigureError + '_ {
    move |e| FigureError {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Draws `series` (label, column, colour, dashed) against time in one panel.
fn time_panel(
    area: &Area<'_>,
    rows: &[TimeseriesRow],
    title: &str,
    y_label: &str,
    series: &[(String, usize, RGBColor, bool)],
    path: &Path,
) -> Result<(), FigureError> {
    let t_end = rows.last().map_or(1.0, |r| r.t_s()).max(1e-3);
    let t_start = rows.first().map_or(0.0, |r| r.t_s()).min(t_end - 1e-3);
    let (lo, hi) = range(series.iter().flat_map(|(_, c, _, _)| column(rows, *c)));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 16))
        .margin(8)
        .x_label_area_size(28)
        .y_label_area_size(60)
        .build_cartesian_2d(t_start..t_end, lo..hi)
        .map_err(err(path))?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_label)
        .label_style(("sans-serif", 11))
        .draw()
        .map_err(err(path))?;
    for (label, c, colour, dashed) in series {
        let points = envelope(rows, *c);
        let style = ShapeStyle {
            color: colour.to_rgba(),
            filled: false,
            stroke_width: 1,
        };
        if *dashed {
            chart
                .draw_series(DashedLineSeries::new(points, 4, 3, style))
                .map_err(err(path))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], style));
        } else {
            chart
                .draw_series(LineSeries::new(points, style))
                .map_err(err(path))?
                .label(label.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], style));
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 10))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err(path))?;
    Ok(())
}

/// Writes the run's figure to `path` (SVG). The time panels start after the take-off
/// transient; the 3D panel shows the whole flight.
pub fn write_run_figure(
    path: &Path,
    title: &str,
    timeseries: &Timeseries,
    has_fdd: bool,
) -> Result<(), FigureError> {
    let step = timeseries.rows.len().div_ceil(MAX_POINTS).max(1);
    let sparse: Vec<TimeseriesRow> = timeseries.rows.iter().step_by(step).copied().collect();
    let settled: Vec<TimeseriesRow> =
        match timeseries.rows.iter().position(|r| r.t_s() >= PLOT_FROM_S) {
            Some(i) if timeseries.rows.len() - i > 1 => timeseries.rows[i..].to_vec(),
            _ => timeseries.rows.clone(),
        };
    let rows = &settled;
    let panels = if has_fdd { 5 } else { 4 };
    let root = SVGBackend::new(path, (1000, 330 * panels as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(err(path))?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(err(path))?;
    let areas = root.split_evenly((panels, 1));

    // 1. Trajectory in 3D against the reference.
    {
        let rows = &sparse;
        let (x0, x1) = range(column(rows, 1).chain(column(rows, 4)));
        let (y0, y1) = range(column(rows, 2).chain(column(rows, 5)));
        let (z0, z1) = range(column(rows, 3).chain(column(rows, 6)));
        let mut chart = ChartBuilder::on(&areas[0])
            .caption(
                "trajectory (solid) and reference (dashed), m",
                ("sans-serif", 16),
            )
            .margin(8)
            .build_cartesian_3d(x0..x1, z0..z1, y0..y1)
            .map_err(err(path))?;
        chart.with_projection(|mut p| {
            p.pitch = 0.35;
            p.yaw = 0.6;
            p.scale = 0.8;
            p.into_matrix()
        });
        chart
            .configure_axes()
            .label_style(("sans-serif", 10))
            .draw()
            .map_err(err(path))?;
        let reference = rows.iter().map(|r| (r.0[4], r.0[6], r.0[5]));
        let style = ShapeStyle {
            color: PALETTE[7].to_rgba(),
            filled: false,
            stroke_width: 1,
        };
        chart
            .draw_series(DashedLineSeries::new(reference, 4, 3, style))
            .map_err(err(path))?;
        let flown = rows.iter().map(|r| (r.0[1], r.0[3], r.0[2]));
        chart
            .draw_series(LineSeries::new(flown, PALETTE[0].stroke_width(1)))
            .map_err(err(path))?;
    }
    // 2. Position errors.
    {
        let mut rows_err = rows.clone();
        for r in &mut rows_err {
            // Reuse the reference columns for the per-axis errors p − p_ref.
            for k in 0..3 {
                r.0[4 + k] = r.0[1 + k] - r.0[4 + k];
            }
        }
        let series = vec![
            ("x error".to_string(), 4, PALETTE[0], false),
            ("y error".to_string(), 5, PALETTE[1], false),
            ("z error".to_string(), 6, PALETTE[2], false),
        ];
        time_panel(
            &areas[1],
            &rows_err,
            "position error (after take-off)",
            "m",
            &series,
            path,
        )?;
    }
    // 3. Rotor speeds.
    let rotors: Vec<(String, usize, RGBColor, bool)> = (0..8)
        .map(|i| (format!("ω{}", i + 1), 26 + i, PALETTE[i], false))
        .collect();
    time_panel(&areas[2], rows, "rotor speeds", "rad/s", &rotors, path)?;
    // 4. Control torques.
    let torques = vec![
        ("τφ".to_string(), 21, PALETTE[0], false),
        ("τθ".to_string(), 22, PALETTE[1], false),
        ("τψ".to_string(), 23, PALETTE[2], false),
    ];
    time_panel(
        &areas[3],
        rows,
        "control torques (virtual input U)",
        "N·m",
        &torques,
        path,
    )?;
    // 5. Residuals against thresholds.
    if has_fdd {
        let tail = COLUMNS - 7;
        let mut scaled = rows.clone();
        for r in &mut scaled {
            // Residuals normalised by their thresholds: the detection line is ±1 on every axis.
            for k in 0..3 {
                let th = r.0[tail + 3 + k];
                r.0[tail + k] = if th > 0.0 { r.0[tail + k] / th } else { 0.0 };
                r.0[tail + 3 + k] = 1.0;
            }
        }
        let series = vec![
            ("r_φ / threshold".to_string(), tail, PALETTE[0], false),
            ("r_θ / threshold".to_string(), tail + 1, PALETTE[1], false),
            ("r_ψ / threshold".to_string(), tail + 2, PALETTE[2], false),
            ("threshold".to_string(), tail + 3, PALETTE[3], true),
        ];
        time_panel(
            &areas[4],
            &scaled,
            "Thau observer residuals, normalised by their thresholds",
            "r / threshold",
            &series,
            path,
        )?;
    }
    root.present().map_err(err(path))?;
    Ok(())
}

/// Why a run folder's figure could not be drawn from the folder.
#[derive(Debug, thiserror::Error)]
pub enum PlotRunError {
    /// summary.json or timeseries.csv is missing or unreadable.
    #[error("cannot read {path}")]
    Read {
        path: String,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// The time series has no row (e.g. the run was made with `--log none`).
    #[error("{path} holds no row to draw")]
    Empty { path: String },
    /// Drawing failed.
    #[error(transparent)]
    Draw(#[from] FigureError),
}

/// The title of a run's figure.
pub fn run_title(scenario: &str, method: &str) -> String {
    format!("{scenario} — {method}")
}

/// Draws `dir/figure.svg` from the run folder's own files (`summary.json` for the title and
/// whether the method has an FDD, `timeseries.csv` for the curves): what `octo plot` does, and
/// what `octo run` does after the run. Returns the figure's path.
pub fn plot_run_folder(dir: &Path) -> Result<std::path::PathBuf, PlotRunError> {
    use shared_types::run_folder::RunFolder;
    let folder = RunFolder::at(dir);
    let summary = folder.read_summary().map_err(|e| PlotRunError::Read {
        path: folder.file(RunFolder::SUMMARY).display().to_string(),
        source: Box::new(e),
    })?;
    let csv_path = folder.file(RunFolder::TIMESERIES);
    let read = |source: Box<dyn std::error::Error + Send + Sync>| PlotRunError::Read {
        path: csv_path.display().to_string(),
        source,
    };
    let file = std::fs::File::open(&csv_path).map_err(|e| read(Box::new(e)))?;
    let timeseries =
        Timeseries::read_csv(std::io::BufReader::new(file)).map_err(|e| read(Box::new(e)))?;
    if timeseries.rows.is_empty() {
        return Err(PlotRunError::Empty {
            path: csv_path.display().to_string(),
        });
    }
    let has_fdd = shared_types::scenario::Method::from_name(&summary.method)
        .is_some_and(shared_types::scenario::Method::has_fdd);
    let path = folder.file(RunFolder::FIGURE);
    write_run_figure(
        &path,
        &run_title(&summary.scenario, &summary.method),
        &timeseries,
        has_fdd,
    )?;
    Ok(path)
}
