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
    let root = SVGBackend::new(path, (900, 900)).into_drawing_area();
    let mut chart = crate::plots::square_chart(
        &root,
        "Automatic footsteps: feet placed, plan at the push, CoM and ZMP",
        20,
        &pts,
    )?;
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
