//! SVG figures: per-QP time (the paper's Fig. 1), active-set differences
//! (Fig. 2) and a top view of footprints, ZMP and CoM.

use std::path::Path;

use plotters::prelude::*;

use crate::closed_loop::{Scenario, VariantRun};
use crate::report::SimulationResult;

fn color(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

/// A log axis label: `0.1`, `1`, `10`, `100`, `1e3`, `1e4`, ...
fn decade_label(v: &f64) -> String {
    if *v >= 1e3 {
        format!("{:.0e}", v)
    } else if *v >= 1.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// An integer axis label (counts).
fn count_label(v: &f64) -> String {
    format!("{v:.0}")
}

/// Runs whose series `f` are equal, grouped in order of first appearance:
/// each group's indices into `runs`.
fn identical_groups<T: PartialEq>(
    runs: &[VariantRun],
    f: impl Fn(&VariantRun) -> T,
) -> Vec<Vec<usize>> {
    let mut groups: Vec<(T, Vec<usize>)> = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let key = f(run);
        match groups.iter_mut().find(|(k, _)| *k == key) {
            Some((_, g)) => g.push(i),
            None => groups.push((key, vec![i])),
        }
    }
    groups.into_iter().map(|(_, g)| g).collect()
}

/// The names of the runs `group`, joined by " = ".
fn group_label(runs: &[VariantRun], group: &[usize]) -> String {
    let names: Vec<&str> = group.iter().map(|&i| runs[i].variant.name()).collect();
    names.join(" = ")
}

fn err<E: std::fmt::Debug>(e: E) -> String {
    format!("{e:?}")
}

/// Write `fig1_time.svg`, `fig2_active.svg` and `top_view.svg` into `dir`.
pub fn write_all(dir: &Path, scn: &Scenario, result: &SimulationResult) -> Result<(), String> {
    fig1(&dir.join("fig1_time.svg"), scn, &result.runs)?;
    fig2(
        &dir.join("fig2_active.svg"),
        scn,
        &result.runs,
        &result.reference,
    )?;
    top_view(
        &dir.join("top_view.svg"),
        scn,
        &result.runs,
        &result.reference,
    )?;
    Ok(())
}

/// Per-QP time of each variant over the run, log scale (Fig. 1).
pub fn fig1(path: &Path, scn: &Scenario, runs: &[VariantRun]) -> Result<(), String> {
    let root = SVGBackend::new(path, (1100, 650)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let all = runs
        .iter()
        .flat_map(|r| r.records.iter().map(|x| x.time_us));
    let (lo, hi) = all.fold((f64::INFINITY, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    // Whole decades, so that every decade has its labelled tick, and two
    // decades of headroom above the slowest QP for the legend.
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (
            10f64.powf(lo.max(1e-3).log10().floor()) * 0.999,
            10f64.powf(hi.log10().ceil() + 2.0),
        )
    } else {
        (0.1, 10.0)
    };
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Fig. 1: time per QP (state in to first jerk out)",
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..scn.duration, (lo..hi).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("time [s]")
        .y_desc("time per QP [us]")
        .y_label_formatter(&decade_label)
        .draw()
        .map_err(err)?;
    for (i, run) in runs.iter().enumerate() {
        let c = color(i);
        chart
            .draw_series(LineSeries::new(
                run.records.iter().map(|r| (r.t, r.time_us.max(lo))),
                c.stroke_width(1),
            ))
            .map_err(err)?
            .label(run.variant.name())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// Exact active-set size, and each variant's difference from the exact
/// active set of the same QP (Fig. 2).
pub fn fig2(
    path: &Path,
    scn: &Scenario,
    runs: &[VariantRun],
    reference: &VariantRun,
) -> Result<(), String> {
    let root = SVGBackend::new(path, (1100, 800)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, bottom) = root.split_vertically(320);
    let amax = reference
        .records
        .iter()
        .map(|r| r.active_exact)
        .max()
        .unwrap_or(1)
        .max(1) as f64;
    let mut c1 = ChartBuilder::on(&top)
        .caption(
            "Fig. 2: exact number of active constraints",
            ("sans-serif", 22),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..scn.duration, 0.0..amax + 1.0)
        .map_err(err)?;
    c1.configure_mesh()
        .x_desc("time [s]")
        .y_desc("active rows")
        .y_label_formatter(&count_label)
        .draw()
        .map_err(err)?;
    c1.draw_series(LineSeries::new(
        reference
            .records
            .iter()
            .map(|r| (r.t, r.active_exact as f64)),
        BLACK.stroke_width(1),
    ))
    .map_err(err)?;

    let diffs = |r: &VariantRun| {
        r.records
            .iter()
            .map(|x| x.active as f64 - x.active_exact as f64)
            .collect::<Vec<_>>()
    };
    let (dlo, dhi) = runs
        .iter()
        .flat_map(diffs)
        .fold((0.0f64, 0.0f64), |(a, b), x| (a.min(x), b.max(x)));
    let mut c2 = ChartBuilder::on(&bottom)
        .caption(
            "active rows found minus exact active rows of the same QP",
            ("sans-serif", 18),
        )
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..scn.duration, (dlo - 1.0)..(dhi + 1.0))
        .map_err(err)?;
    c2.configure_mesh()
        .x_desc("time [s]")
        .y_desc("difference")
        .y_label_formatter(&count_label)
        .draw()
        .map_err(err)?;
    // Variants with the same differences on every QP are one line, named
    // together in the legend, instead of lines hidden under each other; the
    // first group (usually the exact variants, at 0) is drawn last, on top.
    for group in identical_groups(runs, diffs).into_iter().rev() {
        let (i, run) = (group[0], &runs[group[0]]);
        let c = color(i);
        c2.draw_series(LineSeries::new(
            run.records
                .iter()
                .map(|x| (x.t, x.active as f64 - x.active_exact as f64)),
            c.stroke_width(1),
        ))
        .map_err(err)?
        .label(group_label(runs, &group))
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    c2.configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}

/// An SVG chart of equal scales on both axes around the finite points
/// `pts` (0.1 m of padding; the unit square when none is finite), white,
/// captioned, with axes in metres: the frame of the top views.
pub(crate) fn square_chart<'a, 'b>(
    root: &'a DrawingArea<SVGBackend<'b>, plotters::coord::Shift>,
    caption: &str,
    caption_size: u32,
    pts: &[[f64; 2]],
) -> Result<
    ChartContext<
        'a,
        SVGBackend<'b>,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    String,
> {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in pts.iter().filter(|p| p[0].is_finite() && p[1].is_finite()) {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    let pad = 0.1;
    let side = (x1 - x0 + 2.0 * pad).max(y1 - y0 + 2.0 * pad);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", caption_size))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(
            (cx - side / 2.0)..(cx + side / 2.0),
            (cy - side / 2.0)..(cy + side / 2.0),
        )
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Footprints used during the run, the exact run's ZMP and CoM, and every
/// variant's CoM.
pub fn top_view(
    path: &Path,
    scn: &Scenario,
    runs: &[VariantRun],
    reference: &VariantRun,
) -> Result<(), String> {
    let t_end = scn.duration + scn.lipm.period;
    let supports: Vec<_> = scn
        .plan
        .supports()
        .iter()
        .filter(|s| s.start <= t_end)
        .collect();
    let mut pts: Vec<[f64; 2]> = supports.iter().flat_map(|s| s.corners()).collect();
    pts.extend(reference.records.iter().map(|r| r.com));
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    let mut chart = square_chart(&root, "Top view: footprints, ZMP and CoM paths", 22, &pts)?;
    let foot = RGBColor(120, 120, 120);
    chart
        .draw_series(supports.iter().map(|s| {
            let mut c: Vec<(f64, f64)> = s.corners().iter().map(|p| (p[0], p[1])).collect();
            c.push(c[0]);
            PathElement::new(c, foot.stroke_width(1))
        }))
        .map_err(err)?
        .label("footprints (support rectangles)")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], foot.stroke_width(1)));
    let zmp = BLACK;
    chart
        .draw_series(DashedLineSeries::new(
            reference.records.iter().map(|r| (r.zmp[0], r.zmp[1])),
            4,
            3,
            zmp.stroke_width(1),
        ))
        .map_err(err)?
        .label("ZMP (structured-cold-exact), dashed")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], zmp.stroke_width(1)));
    // CoM paths within 1 mm of each other on every tick are drawn once and
    // named together; the others keep their own line and colour.
    let tol = 1e-3;
    let mut groups: Vec<Vec<usize>> = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        let close = |g: &Vec<usize>| {
            let a = &runs[g[0]].records;
            a.len() == run.records.len()
                && a.iter().zip(&run.records).all(|(p, q)| {
                    (p.com[0] - q.com[0]).abs() <= tol && (p.com[1] - q.com[1]).abs() <= tol
                })
        };
        match groups.iter_mut().find(|g| close(g)) {
            Some(g) => g.push(i),
            None => groups.push(vec![i]),
        }
    }
    for (k, group) in groups.iter().enumerate() {
        let c = color(group[0]);
        let names: Vec<&str> = group.iter().map(|&i| runs[i].variant.name()).collect();
        let label = if group.len() > 1 {
            format!("CoM, within 1 mm: {}", names.join(", "))
        } else {
            format!("CoM {}", names[0])
        };
        // Wider lines first, so that a later, distinct path stays visible on top.
        let width = if k == 0 { 3 } else { 1 };
        chart
            .draw_series(LineSeries::new(
                runs[group[0]].records.iter().map(|r| (r.com[0], r.com[1])),
                c.stroke_width(width),
            ))
            .map_err(err)?
            .label(label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}
