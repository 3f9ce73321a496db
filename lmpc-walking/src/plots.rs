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
    let (lo, hi) = if lo.is_finite() && hi > 0.0 {
        (lo.max(1e-3) / 1.5, hi * 1.5)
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
    let (top, bottom) = root.split_vertically(300);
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
        .x_label_area_size(35)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..scn.duration, 0.0..amax + 1.0)
        .map_err(err)?;
    c1.configure_mesh()
        .y_desc("active rows")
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
        .draw()
        .map_err(err)?;
    for (i, run) in runs.iter().enumerate() {
        let c = color(i);
        c2.draw_series(LineSeries::new(
            run.records
                .iter()
                .map(|x| (x.t, x.active as f64 - x.active_exact as f64)),
            c.stroke_width(1),
        ))
        .map_err(err)?
        .label(run.variant.name())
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
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &pts {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    if !(x0.is_finite() && y0.is_finite()) {
        (x0, x1, y0, y1) = (-1.0, 1.0, -1.0, 1.0);
    }
    // Equal scales on both axes.
    let pad = 0.1;
    let (w, h) = (x1 - x0 + 2.0 * pad, y1 - y0 + 2.0 * pad);
    let side = w.max(h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Top view: footprints, ZMP and CoM", ("sans-serif", 22))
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
    for s in &supports {
        let mut c: Vec<(f64, f64)> = s.corners().iter().map(|p| (p[0], p[1])).collect();
        c.push(c[0]);
        chart
            .draw_series(std::iter::once(PathElement::new(c, BLACK.stroke_width(1))))
            .map_err(err)?;
    }
    chart
        .draw_series(LineSeries::new(
            reference.records.iter().map(|r| (r.zmp[0], r.zmp[1])),
            RED.stroke_width(1),
        ))
        .map_err(err)?
        .label("ZMP (structured-cold-exact)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    for (i, run) in runs.iter().enumerate() {
        let c = color(i);
        chart
            .draw_series(LineSeries::new(
                run.records.iter().map(|r| (r.com[0], r.com[1])),
                c.stroke_width(1),
            ))
            .map_err(err)?
            .label(format!("CoM {}", run.variant.name()))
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
