//! Pictures: trajectories and force-closure maps, as PNG (or SVG when the file name ends in `.svg`).
//!
//! Text is drawn with a system TrueType font (DejaVu Sans, Debian's `fonts-dejavu-core`, or
//! Liberation Sans); without one, plotting fails with an error that says so.

use plotters::prelude::*;
use std::path::Path;
use std::sync::OnceLock;
use tendon_joint::geometry::rotation::rotation_from_angles;
use tendon_joint::scenario::Sample;
use tendon_joint::statics::closure_margin;
use tendon_joint::Layout;

const FONT_PATHS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Why a plot was not written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlotError {
    /// No font to draw text with.
    #[error(
        "no TrueType font found for plot text (looked in {0}); install Debian's fonts-dejavu-core"
    )]
    NoFont(String),
    /// The font file could not be parsed.
    #[error("the font file could not be parsed")]
    BadFont,
    /// Nothing to plot, or series that do not fit together.
    #[error("{0}")]
    Data(String),
    /// The drawing backend failed (for example, the file could not be written).
    #[error("{0}")]
    Draw(String),
}

fn ensure_font() -> Result<(), PlotError> {
    static FONT: OnceLock<Result<(), PlotError>> = OnceLock::new();
    FONT.get_or_init(|| {
        let bytes = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or_else(|| PlotError::NoFont(FONT_PATHS.join(", ")))?;
        let leaked: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, leaked)
            .map_err(|_| PlotError::BadFont)
    })
    .clone()
}

fn err(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// Plots a run: reference and simulated angles (deg) over time, and the tensions (N).
pub fn plot_trajectory(path: &Path, samples: &[Sample], title: &str) -> Result<(), PlotError> {
    ensure_font()?;
    let size = (1000, 700);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_trajectory(root, samples, title)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_trajectory(root, samples, title)
    }
}

fn draw_trajectory<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    samples: &[Sample],
    title: &str,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(430);
    let t_end = samples.last().map_or(1.0, |s| s.t).max(1e-9);
    let deg = |v: f64| v.to_degrees();
    let mut amax: f64 = 1.0;
    for s in samples {
        for i in 0..3 {
            amax = amax
                .max(deg(s.theta[i]).abs())
                .max(deg(s.theta_ref[i]).abs());
        }
    }
    amax *= 1.1;
    let mut chart = ChartBuilder::on(&top)
        .caption(title, ("sans-serif", 22))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, -amax..amax)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("angle (deg)")
        .draw()
        .map_err(err)?;
    let curves = [
        ("theta1", RED),
        ("theta2", BLUE),
        ("theta3", RGBColor(0, 140, 0)),
    ];
    for (i, (name, c)) in curves.into_iter().enumerate() {
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| (s.t, deg(s.theta_ref[i]))),
                c.mix(0.4).stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("{name} ref"))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.mix(0.4)));
        chart
            .draw_series(LineSeries::new(
                samples.iter().map(|s| (s.t, deg(s.theta[i]))),
                c.stroke_width(2),
            ))
            .map_err(err)?
            .label(name)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    let tmax = samples
        .iter()
        .flat_map(|s| s.tensions.iter().copied())
        .fold(1e-9, f64::max)
        * 1.1;
    let mut tc = ChartBuilder::on(&bottom)
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(55)
        .build_cartesian_2d(0.0..t_end, 0.0..tmax)
        .map_err(err)?;
    tc.configure_mesh()
        .x_desc("t (s)")
        .y_desc("tension (N)")
        .draw()
        .map_err(err)?;
    let n = samples.first().map_or(0, |s| s.tensions.len());
    for k in 0..n {
        let c = Palette99::pick(k).to_rgba();
        tc.draw_series(LineSeries::new(
            samples.iter().map(|s| (s.t, s.tensions[k])),
            c.stroke_width(1),
        ))
        .map_err(err)?
        .label(format!("t{}", k + 1))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    tc.configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A map of the force-closure margin over tilt (theta1 across, theta2 up, +/-`extent_deg`) at a
/// fixed roll theta3 (deg). Grey: no force closure.
pub fn plot_closure_map(
    path: &Path,
    layout: &Layout,
    roll_deg: f64,
    extent_deg: f64,
) -> Result<(), PlotError> {
    ensure_font()?;
    let size = (720, 640);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_map(root, layout, roll_deg, extent_deg)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_map(root, layout, roll_deg, extent_deg)
    }
}

fn draw_map<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    layout: &Layout,
    roll_deg: f64,
    extent: f64,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("force-closure margin at theta3 = {roll_deg:.0} deg (green: 0.3+, red: near 0, grey: none)"),
            ("sans-serif", 22),
        )
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(-extent..extent, -extent..extent)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("theta1 (deg)")
        .y_desc("theta2 (deg)")
        .draw()
        .map_err(err)?;
    let cells = 120;
    let d = 2.0 * extent / cells as f64;
    let mut rects = Vec::with_capacity(cells * cells);
    for i in 0..cells {
        for j in 0..cells {
            let t1 = -extent + (i as f64 + 0.5) * d;
            let t2 = -extent + (j as f64 + 0.5) * d;
            let rot =
                rotation_from_angles([t1.to_radians(), t2.to_radians(), roll_deg.to_radians()]);
            let m = closure_margin(layout, &rot);
            let colour = if m > 0.0 {
                let v = (m / 0.3).min(1.0);
                HSLColor(0.33 * v, 0.8, 0.45).to_rgba()
            } else {
                RGBColor(210, 210, 210).to_rgba()
            };
            rects.push(Rectangle::new(
                [(t1 - d / 2.0, t2 - d / 2.0), (t1 + d / 2.0, t2 + d / 2.0)],
                colour.filled(),
            ));
        }
    }
    chart.draw_series(rects).map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

/// Tilt maps of the workspace, one panel per roll band (paper section II.C): over the tilt
/// plane (tilt angle `alpha` towards azimuth `beta`, drawn at `(alpha cos beta, alpha sin beta)` in
/// deg), the fraction of the band's sampled rolls that are in the workspace. Dark green: every roll
/// of the band; light: some; grey: none. PNG, or SVG by extension.
pub fn plot_tilt_maps(
    path: &Path,
    maps: &tendon_joint::analysis::workspace::TiltMaps,
    title: &str,
) -> Result<(), PlotError> {
    ensure_font()?;
    if maps.bands.is_empty() {
        return Err(PlotError::Data("no roll bands to plot".into()));
    }
    let panel = 460u32;
    let size = (panel * maps.bands.len() as u32, panel + 40);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_tilt_maps(root, maps, title)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_tilt_maps(root, maps, title)
    }
}

fn draw_tilt_maps<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    maps: &tendon_joint::analysis::workspace::TiltMaps,
    title: &str,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 20)).map_err(err)?;
    let panels = root.split_evenly((1, maps.bands.len()));
    let e = maps.extent.to_degrees();
    let n = maps.cells;
    let d = 2.0 * e / n as f64;
    for ((area, band), values) in panels.iter().zip(&maps.bands).zip(&maps.values) {
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "roll {:.0}..{:.0} deg",
                    band.0.to_degrees(),
                    band.1.to_degrees()
                ),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(35)
            .y_label_area_size(45)
            .build_cartesian_2d(-e..e, -e..e)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("tilt towards +y (deg)")
            .y_desc("tilt towards +z (deg)")
            .draw()
            .map_err(err)?;
        let mut rects = Vec::with_capacity(n * n);
        for iy in 0..n {
            for ix in 0..n {
                let v = values[iy * n + ix];
                if v.is_nan() {
                    continue;
                }
                let x = -e + (ix as f64 + 0.5) * d;
                let y = -e + (iy as f64 + 0.5) * d;
                let colour = if v <= 0.0 {
                    RGBColor(215, 215, 215).to_rgba()
                } else {
                    HSLColor(0.33, 0.7, 0.85 - 0.55 * v).to_rgba()
                };
                rects.push(Rectangle::new(
                    [(x - d / 2.0, y - d / 2.0), (x + d / 2.0, y + d / 2.0)],
                    colour.filled(),
                ));
            }
        }
        chart.draw_series(rects).map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One run of an angle comparison for [`plot_angle_runs`]: a reference and several simulated
/// trajectories of `[theta1, theta2, theta3]` (rad) on the common time base `t` (s).
#[derive(Debug, Clone)]
pub struct AngleRun<'a> {
    /// The run's heading (e.g. "theta1 driven").
    pub title: &'a str,
    /// Times (s).
    pub t: &'a [f64],
    /// Reference angles (rad), one per time.
    pub reference: &'a [[f64; 3]],
    /// The reference's legend label ("reference", "measured", ...).
    pub reference_label: &'a str,
    /// `(legend label, angles (rad))`, each with one entry per time.
    pub series: Vec<(&'a str, &'a [[f64; 3]])>,
    /// The driven angle (0..3): when given, a fourth panel shows each series' error on it,
    /// `theta - theta_ref` (deg).
    pub driven: Option<usize>,
}

/// Plots runs side by side (one column per run), each as three panels theta1, theta2, theta3 (deg)
/// over time: the reference in black, the series in colour (the layout of the paper's Figs. 4-6),
/// and, for a run with a driven angle, a fourth panel with the error on it. PNG, or SVG by
/// extension.
pub fn plot_angle_runs(path: &Path, title: &str, runs: &[AngleRun]) -> Result<(), PlotError> {
    ensure_font()?;
    if runs.is_empty() {
        return Err(PlotError::Data("no runs to plot".into()));
    }
    for r in runs {
        if r.reference.len() != r.t.len() || r.series.iter().any(|(_, s)| s.len() != r.t.len()) {
            return Err(PlotError::Data(format!(
                "run '{}': every series must have one value per time",
                r.title
            )));
        }
    }
    let rows = if runs.iter().any(|r| r.driven.is_some()) {
        4
    } else {
        3
    };
    let size = (760 * runs.len() as u32, 300 * rows as u32);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_angle_runs(root, title, runs, rows)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_angle_runs(root, title, runs, rows)
    }
}

fn draw_angle_runs<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    runs: &[AngleRun],
    rows: usize,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let root = root.titled(title, ("sans-serif", 22)).map_err(err)?;
    let columns = root.split_evenly((1, runs.len()));
    let colours = [
        RGBColor(0, 90, 200),
        RGBColor(220, 60, 0),
        RGBColor(0, 150, 60),
        RGBColor(150, 0, 170),
        RGBColor(120, 120, 0),
    ];
    for (col, run) in columns.iter().zip(runs) {
        let col = col.titled(run.title, ("sans-serif", 18)).map_err(err)?;
        let panels = col.split_evenly((rows, 1));
        let t0 = run.t.first().copied().unwrap_or(0.0);
        let t1 = run.t.last().copied().unwrap_or(1.0).max(t0 + 1e-9);
        // panel i < 3: theta_i; panel 3: the error on the driven angle
        let value = |i: usize, k: usize, th: &[f64; 3]| match (i, run.driven) {
            (3, Some(a)) => (th[a] - run.reference[k][a]).to_degrees(),
            _ => th[i].to_degrees(),
        };
        let n_panels = if run.driven.is_some() { 4 } else { 3 };
        for (i, panel) in panels.iter().enumerate().take(n_panels) {
            let mut lo: f64 = -1.0;
            let mut hi: f64 = 1.0;
            let mut grow = |v: f64| {
                if v.is_finite() {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            };
            for (_, s) in &run.series {
                s.iter()
                    .enumerate()
                    .for_each(|(k, th)| grow(value(i, k, th)));
            }
            if i < 3 {
                run.reference.iter().for_each(|th| grow(th[i].to_degrees()));
            }
            let pad = 0.08 * (hi - lo);
            let mut chart = ChartBuilder::on(panel)
                .margin(8)
                .x_label_area_size(30)
                .y_label_area_size(55)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))
                .map_err(err)?;
            let y_desc = match (i, run.driven) {
                (3, Some(a)) => format!("theta{} - ref (deg)", a + 1),
                _ => format!("theta{} (deg)", i + 1),
            };
            chart
                .configure_mesh()
                .x_desc("t (s)")
                .y_desc(y_desc)
                .draw()
                .map_err(err)?;
            let reference: Vec<(f64, f64)> = if i < 3 {
                run.t
                    .iter()
                    .zip(run.reference)
                    .map(|(t, th)| (*t, th[i].to_degrees()))
                    .collect()
            } else {
                vec![(t0, 0.0), (t1, 0.0)]
            };
            chart
                .draw_series(LineSeries::new(reference, BLACK.stroke_width(2)))
                .map_err(err)?
                .label(run.reference_label)
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                });
            for (k, (label, s)) in run.series.iter().enumerate() {
                let c = colours[k % colours.len()];
                chart
                    .draw_series(LineSeries::new(
                        run.t
                            .iter()
                            .zip(s.iter())
                            .enumerate()
                            .map(|(j, (t, th))| (*t, value(i, j, th))),
                        c.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(*label)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
            }
            if i == 0 {
                chart
                    .configure_series_labels()
                    .position(SeriesLabelPosition::UpperRight)
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()
                    .map_err(err)?;
            }
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

/// One estimate for [`plot_estimates`]: its name, its error against the truth and its standard
/// error, both in its own unit.
pub struct EstimateError<'a> {
    pub name: &'a str,
    pub unit: &'a str,
    pub error: f64,
    pub standard_error: f64,
}

/// Plots estimates against the truth: one row per estimate, its error (estimate - truth) in
/// standard errors as a dot, with bars at +/-1 and a band at +/-3 standard errors. PNG, or SVG by
/// extension.
pub fn plot_estimates(path: &Path, title: &str, rows: &[EstimateError]) -> Result<(), PlotError> {
    ensure_font()?;
    if rows.is_empty() {
        return Err(PlotError::Data("no determined estimate to plot".into()));
    }
    if let Some(r) = rows
        .iter()
        .find(|r| !(r.error.is_finite() && r.standard_error.is_finite() && r.standard_error > 0.0))
    {
        return Err(PlotError::Data(format!(
            "estimate {}: error {} and standard error {} must be finite, the latter > 0",
            r.name, r.error, r.standard_error
        )));
    }
    let size = (900, 140 + 26 * rows.len() as u32);
    if path.extension().is_some_and(|e| e == "svg") {
        let root = SVGBackend::new(path, size).into_drawing_area();
        draw_estimates(root, title, rows)
    } else {
        let root = BitMapBackend::new(path, size).into_drawing_area();
        draw_estimates(root, title, rows)
    }
}

fn draw_estimates<DB: DrawingBackend>(
    root: DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    rows: &[EstimateError],
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(err)?;
    let z: Vec<f64> = rows.iter().map(|r| r.error / r.standard_error).collect();
    let reach = z.iter().fold(4.0_f64, |m, v| m.max(v.abs() + 1.5));
    let n = rows.len() as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(260)
        .build_cartesian_2d(-reach..reach, -0.5..(n - 0.5))
        .map_err(err)?;
    let labels: Vec<String> = rows
        .iter()
        .map(|r| {
            format!(
                "{} ({:+.2e} +/- {:.1e} {})",
                r.name, r.error, r.standard_error, r.unit
            )
        })
        .collect();
    chart
        .configure_mesh()
        .y_labels(rows.len())
        .y_label_formatter(&|y| {
            let k = y.round();
            if (y - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < labels.len() {
                labels[k as usize].clone()
            } else {
                String::new()
            }
        })
        .x_desc("(estimate - truth) / standard error")
        .disable_y_mesh()
        .draw()
        .map_err(err)?;
    // the +/-3 standard-error band and the zero line
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(-3.0, -0.5), (3.0, n - 0.5)],
            RGBColor(0, 150, 60).mix(0.12).filled(),
        )))
        .map_err(err)?;
    chart
        .draw_series(LineSeries::new(
            vec![(0.0, -0.5), (0.0, n - 0.5)],
            BLACK.stroke_width(1),
        ))
        .map_err(err)?;
    for (k, v) in z.iter().enumerate() {
        let y = k as f64;
        let c = if v.abs() <= 3.0 {
            RGBColor(0, 90, 200)
        } else {
            RGBColor(220, 60, 0)
        };
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(v - 1.0, y), (v + 1.0, y)],
                c.stroke_width(2),
            )))
            .map_err(err)?;
        chart
            .draw_series(std::iter::once(Circle::new((*v, y), 4, c.filled())))
            .map_err(err)?;
    }
    root.present().map_err(err)?;
    Ok(())
}
