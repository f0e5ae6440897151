//! SVG plots with plotters' SVG backend.
//!
//! Fonts: without plotters' `ttf` feature, text is laid out by a crude
//! built-in estimate (no font files, no fontconfig) and written as SVG
//! `<text>` elements, which the viewer renders with its own sans-serif font.
//! Labels may therefore be a little wider or narrower than plotters assumed.

use super::{Comparison, EntryKind, EvaluationError, Insensitivity, Sweep};
use crate::execution::JointTrajectory;
use crate::execution::Simulation;
use crate::kinematics::Limits;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};

/// Tableau-10 colours, for joints and planners.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

fn plot_error(path: &Path, e: impl std::fmt::Display) -> EvaluationError {
    EvaluationError::Plot {
        path: path.display().to_string(),
        reason: e.to_string(),
    }
}

/// Draw into an SVG string of `size` px and write it to `path` atomically
/// ([`crate::io::write_atomic`]).
fn render(
    path: &Path,
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend, Shift>) -> Result<(), EvaluationError>,
) -> Result<(), EvaluationError> {
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_error(path, e))?;
        draw(&root)?;
        root.present().map_err(|e| plot_error(path, e))?;
    }
    crate::io::write_atomic(path, |w| std::io::Write::write_all(w, svg.as_bytes())).map_err(
        |source| EvaluationError::Io {
            path: path.display().to_string(),
            source,
        },
    )
}

/// (min, max) of finite values, padded by 5 % (a unit range if empty or flat).
fn padded_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.05 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

/// Decades covering the positive finite values (for log axes).
fn log_range(values: impl IntoIterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.into_iter().filter(|v| v.is_finite() && *v > 0.0) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (1e-3, 1.0);
    }
    (
        10f64.powf(lo.log10().floor()),
        10f64.powf(hi.log10().ceil().max(lo.log10().floor() + 1.0)),
    )
}

/// Tick labels: integers without decimals, trailing zeros trimmed, powers of
/// ten for very small or large magnitudes, and no "-0".
fn tick(v: &f64) -> String {
    let v = *v;
    let a = v.abs();
    if a < 1e-12 {
        return "0".into();
    }
    if !(1e-2..1e5).contains(&a) {
        let e = a.log10().round();
        if (a / 10f64.powf(e) - 1.0).abs() < 1e-6 {
            return format!("{}1e{}", if v < 0.0 { "-" } else { "" }, e as i32);
        }
        return format!("{v:.1e}");
    }
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Axis tick and description font sizes (plotters' built-in layout scales
/// them by 1/1.24).
const TICK_FONT: u32 = 15;
const DESC_FONT: u32 = 17;

fn legend_line(c: RGBColor) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
}

/// One panel of the joint plot: a signal per joint and its limits dashed.
fn joint_panel(
    area: &DrawingArea<SVGBackend, Shift>,
    path: &Path,
    caption: &str,
    y_label: &str,
    t_end: f64,
    series: &[Vec<(f64, f64)>],
    limits: &[(f64, f64)],
) -> Result<(), EvaluationError> {
    let (y0, y1) = padded_range(
        series
            .iter()
            .flatten()
            .map(|p| p.1)
            .chain(limits.iter().flat_map(|l| [l.0, l.1])),
    );
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 18))
        .margin(8)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .build_cartesian_2d(0.0..t_end, y0..y1)
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .light_line_style(WHITE.mix(0.0))
        .y_label_formatter(&tick)
        .label_style(("sans-serif", TICK_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    for (j, s) in series.iter().enumerate() {
        let c = colour(j);
        chart
            .draw_series(LineSeries::new(s.iter().copied(), c.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?;
        let (lo, hi) = limits[j];
        for v in [lo, hi] {
            if v.is_finite() {
                chart
                    .draw_series(DashedLineSeries::new(
                        [(0.0, v), (t_end, v)],
                        6,
                        4,
                        c.mix(0.7).stroke_width(1),
                    ))
                    .map_err(|e| plot_error(path, e))?;
            }
        }
    }
    Ok(())
}

/// A one-row legend: a coloured line and a label per entry, then the dashed
/// limit key.
fn header_legend(
    area: &DrawingArea<SVGBackend, Shift>,
    path: &Path,
    labels: &[String],
    y: i32,
) -> Result<(), EvaluationError> {
    let font = ("sans-serif", 16).into_font();
    let mut x = 20;
    for (j, label) in labels.iter().enumerate() {
        area.draw(&PathElement::new(
            vec![(x, y), (x + 24, y)],
            colour(j).stroke_width(3),
        ))
        .map_err(|e| plot_error(path, e))?;
        area.draw(&Text::new(label.clone(), (x + 30, y - 7), font.clone()))
            .map_err(|e| plot_error(path, e))?;
        x += 40 + 8 * label.chars().count() as i32;
    }
    for k in 0..3 {
        let x0 = x + 9 * k;
        area.draw(&PathElement::new(
            vec![(x0, y), (x0 + 5, y)],
            BLACK.stroke_width(1),
        ))
        .map_err(|e| plot_error(path, e))?;
    }
    area.draw(&Text::new(
        "hardware limits (dashed, joint colour)",
        (x + 30, y - 7),
        font,
    ))
    .map_err(|e| plot_error(path, e))?;
    Ok(())
}

/// Joint positions, velocities, accelerations and jerks of a 1 kHz joint
/// trajectory over time, one colour per joint, each with its hardware limits
/// (dashed). The jerk is the step of the held acceleration divided by dt
/// ([`JointTrajectory::jerk`]).
pub fn plot_joint_trajectory(
    path: impl AsRef<Path>,
    traj: &JointTrajectory,
    limits: &Limits,
    title: &str,
) -> crate::Result<()> {
    let path = path.as_ref();
    traj.validate()?;
    let n = traj.dof();
    if limits.dof() != n {
        return Err(EvaluationError::InvalidOptions(format!(
            "limits for {} joints but the trajectory has {n}",
            limits.dof()
        ))
        .into());
    }
    let t_end = traj.duration().max(traj.dt);
    let col = |m: &nalgebra::DMatrix<f64>, j: usize| -> Vec<(f64, f64)> {
        (0..traj.len()).map(|k| (traj.time(k), m[(k, j)])).collect()
    };
    let q: Vec<_> = (0..n).map(|j| col(&traj.position, j)).collect();
    let dq: Vec<_> = (0..n).map(|j| col(&traj.velocity, j)).collect();
    let ddq: Vec<_> = (0..n).map(|j| col(&traj.acceleration, j)).collect();
    let jerk: Vec<Vec<(f64, f64)>> = (0..n)
        .map(|j| {
            (0..traj.len())
                .map(|k| (traj.time(k), traj.jerk(k, j)))
                .collect()
        })
        .collect();
    let sym = |v: &[f64]| -> Vec<(f64, f64)> { v.iter().map(|&x| (-x, x)).collect() };
    let pos: Vec<(f64, f64)> = limits
        .position_lower
        .iter()
        .zip(&limits.position_upper)
        .map(|(&a, &b)| (a, b))
        .collect();
    let labels: Vec<String> = (1..=n).map(|j| format!("joint {j}")).collect();
    Ok(render(path, (1000, 1340), |root| {
        let (top, rest) = root.split_vertically(80);
        top.draw(&Text::new(
            title.to_string(),
            (20, 10),
            ("sans-serif", 22).into_font(),
        ))
        .map_err(|e| plot_error(path, e))?;
        header_legend(&top, path, &labels, 58)?;
        let areas = rest.split_evenly((4, 1));
        joint_panel(
            &areas[0],
            path,
            "joint positions",
            "q [rad]",
            t_end,
            &q,
            &pos,
        )?;
        joint_panel(
            &areas[1],
            path,
            "joint velocities",
            "q̇ [rad/s]",
            t_end,
            &dq,
            &sym(&limits.velocity),
        )?;
        joint_panel(
            &areas[2],
            path,
            "joint accelerations",
            "q̈ [rad/s²]",
            t_end,
            &ddq,
            &sym(&limits.acceleration),
        )?;
        joint_panel(
            &areas[3],
            path,
            "joint jerks (1 kHz steps of q̈)",
            "jerk [rad/s³]",
            t_end,
            &jerk,
            &sym(&limits.jerk),
        )
    })?)
}

/// θ(t) of one simulation, for [`plot_theta`].
#[derive(Debug, Clone, Copy)]
pub struct ThetaSeries<'a> {
    /// Legend text.
    pub label: &'a str,
    /// The simulation (θ at `theta_index` of the states).
    pub simulation: &'a Simulation,
    /// Index of θ in the state.
    pub theta_index: usize,
}

/// The beam angle θ(t) of several simulations and the rest angle θ* (rad,
/// dashed), over [0, `t_end`] s.
pub fn plot_theta(
    path: impl AsRef<Path>,
    title: &str,
    series: &[ThetaSeries],
    theta_eq: f64,
    t_end: f64,
) -> Result<(), EvaluationError> {
    let path = path.as_ref();
    if !(t_end.is_finite() && t_end > 0.0) || series.is_empty() {
        return Err(EvaluationError::InvalidOptions(format!(
            "θ plot needs a positive time window (got {t_end} s) and at least one series"
        )));
    }
    let mut data = Vec::with_capacity(series.len());
    for s in series {
        let sim = s.simulation;
        if s.theta_index >= sim.states.ncols() {
            return Err(EvaluationError::InvalidOptions(format!(
                "θ index {} is outside the {} state columns of '{}'",
                s.theta_index,
                sim.states.ncols(),
                s.label
            )));
        }
        let pts: Vec<(f64, f64)> = (0..sim.len())
            .map(|k| (sim.time(k), sim.states[(k, s.theta_index)]))
            .take_while(|p| p.0 <= t_end)
            .collect();
        data.push(pts);
    }
    render(path, (1000, 500), |root| {
        let (y0, y1) = padded_range(data.iter().flatten().map(|p| p.1).chain([theta_eq]));
        // Headroom for the legend above the curves.
        let y1 = y1 + 0.06 * (series.len() + 1) as f64 * (y1 - y0);
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..t_end, y0..y1)
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("t [s]")
            .y_desc("θ [rad]")
            .light_line_style(WHITE.mix(0.0))
            .y_label_formatter(&tick)
            .label_style(("sans-serif", TICK_FONT))
            .axis_desc_style(("sans-serif", DESC_FONT))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (i, (s, pts)) in series.iter().zip(&data).enumerate() {
            let c = colour(i);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
                .map_err(|e| plot_error(path, e))?
                .label(s.label)
                .legend(legend_line(c));
        }
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, theta_eq), (t_end, theta_eq)],
                8,
                5,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| plot_error(path, e))?
            .label("θ* (rest angle at the goal)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], BLACK.stroke_width(1)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| plot_error(path, e))
    })
}

/// Grouped bars of V/V_aOCP [%] (log scale): one group per plant, one bar per
/// entry except the aOCP (the 100 % line). Hatched-free: infeasible motions
/// are drawn pale and marked "(infeasible)" in the legend.
pub fn plot_residual_comparison(
    path: impl AsRef<Path>,
    comparison: &Comparison,
) -> Result<(), EvaluationError> {
    let path = path.as_ref();
    let c = comparison;
    let groups = c.mismatches.len();
    let bars: Vec<usize> = (1..c.entries.len()).collect();
    if groups == 0 || bars.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "nothing to compare: need at least one plant and one entry besides the aOCP".into(),
        ));
    }
    let values: Vec<Vec<f64>> = bars
        .iter()
        .map(|&i| (0..groups).map(|m| c.ratio(i, m)).collect())
        .collect();
    let (lo, _) = log_range(values.iter().flatten().copied());
    let hi = 1e4; // headroom above 100 % for the legend
    let centres: Vec<f64> = (0..groups).map(|g| g as f64 + 0.5).collect();
    let labels: Vec<String> = c.mismatches.iter().map(|m| m.to_string()).collect();
    let width = 0.8 / bars.len() as f64;
    let title = format!(
        "{}: residual vibration relative to the aOCP at t_f = {:.2} s (simulation)",
        c.task, c.entries[0].travel_time
    );
    render(path, (1300, 600), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(&title, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(0.0..groups as f64, (lo..hi).log_scale())
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_desc("plant (model mismatch)")
            .y_desc("V / V_aOCP [%]")
            .x_label_formatter(&|_| String::new())
            .y_label_formatter(&tick)
            .label_style(("sans-serif", TICK_FONT))
            .axis_desc_style(("sans-serif", DESC_FONT))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        // Group names centred under each group (the axis has no categories).
        let style = ("sans-serif", TICK_FONT)
            .into_font()
            .into_text_style(root)
            .pos(Pos::new(HPos::Center, VPos::Top));
        for (centre, label) in centres.iter().zip(&labels) {
            let (px, py) = chart.backend_coord(&(*centre, lo));
            root.draw(&Text::new(label.clone(), (px, py + 6), style.clone()))
                .map_err(|e| plot_error(path, e))?;
        }
        for (b, &i) in bars.iter().enumerate() {
            let e = &c.entries[i];
            let col = colour(b);
            let style = if e.is_feasible() {
                col.filled()
            } else {
                col.mix(0.35).filled()
            };
            let rects = (0..groups).filter_map(|g| {
                let v = values[b][g];
                (v.is_finite() && v > 0.0).then(|| {
                    let x0 = g as f64 + 0.1 + b as f64 * width;
                    Rectangle::new([(x0, lo), (x0 + width * 0.9, v)], style)
                })
            });
            let label = format!(
                "{} t_f = {:.3} s{}{}",
                e.label,
                e.travel_time,
                if e.paper_choice {
                    " (paper's choice)"
                } else {
                    ""
                },
                if e.is_feasible() { "" } else { " (infeasible)" }
            );
            chart
                .draw_series(rects)
                .map_err(|e| plot_error(path, e))?
                .label(label)
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], style));
        }
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, 100.0), (groups as f64, 100.0)],
                8,
                5,
                BLACK.stroke_width(1),
            ))
            .map_err(|e| plot_error(path, e))?
            .label("aOCP = 100 %")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 8, y)], BLACK.stroke_width(1)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_error(path, e))
    })
}

fn tradeoff_panel<X>(
    area: &DrawingArea<SVGBackend, Shift>,
    path: &Path,
    sweep: &Sweep,
    plant: usize,
    x: X,
    y: (f64, f64),
) -> Result<(), EvaluationError>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("plant: {}", sweep.mismatches[plant]),
            ("sans-serif", 17),
        )
        .margin(8)
        .x_label_area_size(38)
        .y_label_area_size(75)
        .build_cartesian_2d(x, (y.0..y.1).log_scale())
        .map_err(|e| plot_error(path, e))?;
    chart
        .configure_mesh()
        .x_desc("motion duration [s]")
        .y_desc("V = ∫|θ − θ*| dt [rad·s]")
        .y_label_formatter(&tick)
        .label_style(("sans-serif", TICK_FONT))
        .axis_desc_style(("sans-serif", DESC_FONT))
        .draw()
        .map_err(|e| plot_error(path, e))?;
    let mut curves: Vec<(String, Vec<(f64, f64)>)> = vec![
        (
            "OCP (11)".into(),
            sweep
                .points
                .iter()
                .filter(|p| p.ocp.is_feasible())
                .map(|p| (p.ocp.duration, p.ocp.residual[plant]))
                .collect(),
        ),
        (
            "aOCP".into(),
            sweep
                .points
                .iter()
                .filter(|p| p.aocp.is_feasible())
                .map(|p| (p.aocp.duration, p.aocp.residual[plant]))
                .collect(),
        ),
    ];
    for (k, kind) in sweep.shapers.iter().enumerate() {
        curves.push((
            format!("{kind} IS ({}) of the aOCP", sweep.space),
            sweep
                .points
                .iter()
                .filter(|p| p.shaped[k].is_feasible())
                .map(|p| (p.shaped[k].duration, p.shaped[k].residual[plant]))
                .collect(),
        ));
    }
    for (i, (label, pts)) in curves.iter().enumerate() {
        let c = colour(i);
        let pts: Vec<(f64, f64)> = pts
            .iter()
            .copied()
            .filter(|p| p.1.is_finite() && p.1 > 0.0)
            .collect();
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), c.stroke_width(2)))
            .map_err(|e| plot_error(path, e))?
            .label(label.as_str())
            .legend(legend_line(c));
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))
            .map_err(|e| plot_error(path, e))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()
        .map_err(|e| plot_error(path, e))
}

/// The trade-off curve: residual vibration V (log scale) against the motion's
/// duration for the OCP, the aOCP and each shaped aOCP (at t_f + the
/// shaper's duration), one panel per plant. Infeasible points are left out.
pub fn plot_tradeoff(path: impl AsRef<Path>, sweep: &Sweep) -> Result<(), EvaluationError> {
    let path = path.as_ref();
    let plants = sweep.mismatches.len();
    if plants == 0 || sweep.points.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "empty sweep: nothing to plot".into(),
        ));
    }
    let durations = sweep.points.iter().flat_map(|p| {
        std::iter::once(&p.ocp)
            .chain(std::iter::once(&p.aocp))
            .chain(p.shaped.iter())
            .filter(|o| o.is_feasible())
            .map(|o| o.duration)
            .collect::<Vec<_>>()
    });
    let (x0, x1) = padded_range(durations);
    let residuals = sweep.points.iter().flat_map(|p| {
        let ok = |o: &super::SweepOutcome| o.is_feasible();
        let mut v: Vec<f64> = Vec::new();
        for o in std::iter::once(&p.ocp)
            .chain(std::iter::once(&p.aocp))
            .chain(p.shaped.iter())
        {
            if ok(o) {
                v.extend(o.residual.iter().copied());
            }
        }
        v
    });
    let y = log_range(residuals);
    let cols = if plants > 1 { 2 } else { 1 };
    let rows = plants.div_ceil(cols);
    let title = format!(
        "{}: residual vibration vs travel time (shapers at ω_lin = {:.2} rad/s)",
        sweep.task, sweep.design_frequency
    );
    render(path, (700 * cols as u32, 40 + 480 * rows as u32), |root| {
        let (top, rest) = root.split_vertically(40);
        top.draw(&Text::new(
            title.clone(),
            (20, 10),
            ("sans-serif", 21).into_font(),
        ))
        .map_err(|e| plot_error(path, e))?;
        let areas = rest.split_evenly((rows, cols));
        for (m, area) in areas.iter().enumerate().take(plants) {
            tradeoff_panel(area, path, sweep, m, x0..x1, y)?;
        }
        Ok(())
    })
}

/// Insensitivity curves: V / V_ref (%, log scale) against ω_n,plant /
/// ω_n,planning, one line per motion ([`super::insensitivity`]).
pub fn plot_insensitivity(
    path: impl AsRef<Path>,
    curves: &Insensitivity,
    title: &str,
) -> Result<(), EvaluationError> {
    let path = path.as_ref();
    if curves.ratios.is_empty() || curves.curves.is_empty() {
        return Err(EvaluationError::InvalidOptions(
            "empty insensitivity table: nothing to plot".into(),
        ));
    }
    let (x0, x1) = padded_range(curves.ratios.iter().copied());
    let y = log_range(curves.curves.iter().flat_map(|c| c.percent.iter().copied()));
    render(path, (760, 520), |root| {
        let mut chart = ChartBuilder::on(root)
            .caption(title, ("sans-serif", 19))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(75)
            .build_cartesian_2d(x0..x1, (y.0..y.1).log_scale())
            .map_err(|e| plot_error(path, e))?;
        chart
            .configure_mesh()
            .x_desc("ω_n of the plant / ω_n of the planning model")
            .y_desc("V / V_ref [%]")
            .y_label_formatter(&tick)
            .label_style(("sans-serif", TICK_FONT))
            .axis_desc_style(("sans-serif", DESC_FONT))
            .draw()
            .map_err(|e| plot_error(path, e))?;
        for (i, c) in curves.curves.iter().enumerate() {
            let colour = colour(i);
            let pts: Vec<(f64, f64)> = curves
                .ratios
                .iter()
                .copied()
                .zip(c.percent.iter().copied())
                .filter(|p| p.1.is_finite() && p.1 > 0.0)
                .collect();
            chart
                .draw_series(LineSeries::new(pts, colour.stroke_width(2)))
                .map_err(|e| plot_error(path, e))?
                .label(format!("{} ({:.2} s)", c.label, c.duration))
                .legend(legend_line(colour));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()
            .map_err(|e| plot_error(path, e))
    })
}

impl Comparison {
    /// Write the comparison's plots into `dir` (created if missing):
    /// `<task>_joints_<entry>.svg` for the aOCP, the OCP at t_f1 and each
    /// shaped motion, `<task>_theta.svg` (θ(t) on the nominal plant) and
    /// `<task>_residual.svg` (the grouped bars). Returns the files written.
    pub fn write_plots(
        &self,
        dir: impl AsRef<Path>,
        limits: &Limits,
    ) -> crate::Result<Vec<PathBuf>> {
        let dir = dir.as_ref();
        std::fs::create_dir_all(dir).map_err(|source| EvaluationError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let task = self.task.to_ascii_lowercase();
        let mut files = Vec::new();
        let mut first_ocp = true;
        let mut theta_series = Vec::new();
        let mut labels = Vec::new();
        for e in &self.entries {
            let slug = match e.kind {
                EntryKind::Aocp => "aocp".to_string(),
                EntryKind::Ocp if first_ocp => {
                    first_ocp = false;
                    "ocp_tf1".to_string()
                }
                EntryKind::Ocp | EntryKind::Robust => String::new(),
                EntryKind::Shaped { kind, space } => {
                    format!(
                        "{}_{}",
                        kind.name().to_ascii_lowercase(),
                        space.to_string().to_ascii_lowercase()
                    )
                }
            };
            if let (false, Some(traj)) = (slug.is_empty(), &e.trajectory) {
                let file = dir.join(format!("{task}_joints_{slug}.svg"));
                plot_joint_trajectory(
                    &file,
                    traj,
                    limits,
                    &format!(
                        "{} {} (t_f = {:.3} s{}): 1 kHz joint reference and hardware limits",
                        self.task,
                        e.label,
                        e.travel_time,
                        if e.is_feasible() { "" } else { ", INFEASIBLE" }
                    ),
                )?;
                files.push(file);
            }
            if let Some(x) = &e.nominal {
                labels.push(format!("{} t_f = {:.3} s", e.label, e.travel_time));
                theta_series.push((x, e.travel_time));
            }
        }
        if let Some((first, _)) = theta_series.first() {
            let theta_eq = first.residual.theta_eq;
            let t_end = theta_series.iter().map(|s| s.1).fold(0.0, f64::max) + 1.5;
            let series: Vec<ThetaSeries> = theta_series
                .iter()
                .zip(&labels)
                .map(|((x, _), label)| ThetaSeries {
                    label,
                    simulation: &x.simulation,
                    theta_index: limits.dof(),
                })
                .collect();
            let file = dir.join(format!("{task}_theta.svg"));
            plot_theta(
                &file,
                &format!(
                    "{}: beam angle on the nominal plant (simulation)",
                    self.task
                ),
                &series,
                theta_eq,
                t_end,
            )?;
            files.push(file);
        }
        let file = dir.join(format!("{task}_residual.svg"));
        plot_residual_comparison(&file, self)?;
        files.push(file);
        Ok(files)
    }
}
