//! The top view of a walk with automatic footsteps: the feet as finally
//! placed, the plan at the push (landed and planned feet), the CoM and ZMP
//! paths.

use std::path::Path;

use plotters::prelude::*;

use super::schedule::Schedule;
use super::walk::{support_of, AutoRun};

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

/// Draw the top view of `run` into `path` (SVG).
pub fn top_view(path: &Path, schedule: &Schedule, run: &AutoRun) -> Result<(), String> {
    let final_feet: Vec<_> = run
        .centers
        .iter()
        .enumerate()
        .map(|(i, &c)| support_of(schedule, i, c))
        .collect();
    let at_push: Vec<_> = run
        .feet_at_push
        .iter()
        .enumerate()
        .map(|(i, &c)| support_of(schedule, i, c))
        .collect();
    let recs = &run.run.records;
    let mut pts: Vec<[f64; 2]> = final_feet.iter().flat_map(|s| s.corners()).collect();
    pts.extend(at_push.iter().flat_map(|s| s.corners()));
    pts.extend(recs.iter().map(|r| r.com));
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
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Automatic footsteps: feet placed, plan at the push, CoM and ZMP",
            ("sans-serif", 20),
        )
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
    let outline = |s: &crate::plan::Support| {
        let mut c: Vec<(f64, f64)> = s.corners().iter().map(|p| (p[0], p[1])).collect();
        c.push(c[0]);
        c
    };
    let grey = RGBColor(110, 110, 110);
    chart
        .draw_series(
            final_feet
                .iter()
                .map(|s| PathElement::new(outline(s), grey.stroke_width(2))),
        )
        .map_err(err)?
        .label("feet as placed")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], grey.stroke_width(2)));
    let red = RGBColor(200, 30, 30);
    chart
        .draw_series(
            at_push
                .iter()
                .map(|s| PathElement::new(outline(s), red.stroke_width(1))),
        )
        .map_err(err)?
        .label("plan at the push (landed and planned feet)")
        .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 20, y + 5)], red.stroke_width(1)));
    chart
        .draw_series(DashedLineSeries::new(
            recs.iter().map(|r| (r.zmp[0], r.zmp[1])),
            4,
            3,
            BLACK.stroke_width(1),
        ))
        .map_err(err)?
        .label("ZMP, dashed")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    chart
        .draw_series(LineSeries::new(
            recs.iter().map(|r| (r.com[0], r.com[1])),
            BLUE.stroke_width(2),
        ))
        .map_err(err)?
        .label("CoM")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(err)?;
    root.present().map_err(err)
}
