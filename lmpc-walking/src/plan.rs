//! Footstep plans and the ZMP constraint rows they induce (eq. 9).
//!
//! A plan is a sequence of support rectangles, each with a start time; the
//! support at time `t` is the last one that started at or before `t`. A
//! rectangle with centre `c`, orientation `theta` and half sizes `(hx, hy)`
//! gives two double-sided rows on the ZMP `z`:
//!
//! ```text
//! c_0 - hx <=  cos(theta) z_x + sin(theta) z_y <= c_0 + hx,   c_0 =  cos(theta) c_x + sin(theta) c_y
//! c_1 - hy <= -sin(theta) z_x + cos(theta) z_y <= c_1 + hy,   c_1 = -sin(theta) c_x + cos(theta) c_y
//! ```

/// One support polygon: a rectangle in the ground plane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "json", derive(serde::Serialize, serde::Deserialize))]
pub struct Support {
    /// Centre `(x, y)`, m.
    pub center: [f64; 2],
    /// Orientation of the rectangle's first axis, rad.
    pub yaw: f64,
    /// Half sizes along the rectangle's own axes, m.
    pub half_size: [f64; 2],
    /// Time at which this support begins, s.
    pub start: f64,
}

impl Support {
    /// The two constraint rows: coefficients on `(z_x, z_y)`, lower and upper bounds.
    pub fn rows(&self) -> SupportRows {
        let (s, c) = self.yaw.sin_cos();
        let d = [[c, s], [-s, c]];
        let mut lo = [0.0; 2];
        let mut hi = [0.0; 2];
        for a in 0..2 {
            let proj = d[a][0] * self.center[0] + d[a][1] * self.center[1];
            lo[a] = proj - self.half_size[a];
            hi[a] = proj + self.half_size[a];
        }
        SupportRows {
            d,
            lo,
            hi,
            center: self.center,
        }
    }

    /// Distance from the point `p` to the rectangle (0 inside).
    pub fn distance_outside(&self, p: [f64; 2]) -> f64 {
        let (s, c) = self.yaw.sin_cos();
        let dx = p[0] - self.center[0];
        let dy = p[1] - self.center[1];
        let lx = c * dx + s * dy;
        let ly = -s * dx + c * dy;
        let ex = (lx.abs() - self.half_size[0]).max(0.0);
        let ey = (ly.abs() - self.half_size[1]).max(0.0);
        ex.hypot(ey)
    }

    /// The four corners, counter-clockwise (for plots).
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (s, c) = self.yaw.sin_cos();
        let [hx, hy] = self.half_size;
        let mut out = [[0.0; 2]; 4];
        for (k, (a, b)) in [(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]
            .into_iter()
            .enumerate()
        {
            out[k] = [
                self.center[0] + c * a - s * b,
                self.center[1] + s * a + c * b,
            ];
        }
        out
    }
}

/// The two rows of a support: row `a` is `lo[a] <= d[a] . z <= hi[a]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportRows {
    /// Row coefficients on `(z_x, z_y)`.
    pub d: [[f64; 2]; 2],
    /// Lower bounds.
    pub lo: [f64; 2],
    /// Upper bounds.
    pub hi: [f64; 2],
    /// The rectangle's centre (the ZMP reference and the cold start, eq. 15).
    pub center: [f64; 2],
}

impl SupportRows {
    /// How far `z` lies outside the rectangle, measured along its rows (0 inside).
    pub fn violation(&self, z: [f64; 2]) -> f64 {
        let mut v = 0.0f64;
        for a in 0..2 {
            let dz = self.d[a][0] * z[0] + self.d[a][1] * z[1];
            v = v.max(self.lo[a] - dz).max(dz - self.hi[a]);
        }
        v
    }
}

/// Why a plan was refused.
#[derive(Debug, Clone, PartialEq)]
pub enum PlanError {
    /// The plan has no support.
    Empty,
    /// The first support must start at time 0.
    FirstStart {
        /// Its start time.
        start: f64,
    },
    /// Start times must increase strictly.
    NotIncreasing {
        /// Index of the offending support.
        index: usize,
    },
    /// A half size is not positive, or a number is not finite.
    BadSupport {
        /// Index of the offending support.
        index: usize,
    },
    /// A centre coordinate or half size is beyond [`MAX_COORDINATE`] in
    /// magnitude (finite, but not a physical plan).
    OutOfRange {
        /// Index of the offending support.
        index: usize,
        /// The offending value, m.
        value: f64,
    },
}

/// Largest accepted `|centre coordinate|` and half size of a support, m.
pub const MAX_COORDINATE: f64 = 1e6;

impl std::fmt::Display for PlanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanError::Empty => write!(f, "the plan has no support"),
            PlanError::FirstStart { start } => {
                write!(f, "the first support starts at {start} s, must start at 0")
            }
            PlanError::NotIncreasing { index } => {
                write!(f, "support {index} does not start after the previous one")
            }
            PlanError::BadSupport { index } => write!(
                f,
                "support {index} has a non-positive half size or a non-finite number"
            ),
            PlanError::OutOfRange { index, value } => write!(
                f,
                "support {index} has a coordinate or half size {value} m beyond {MAX_COORDINATE:e} m"
            ),
        }
    }
}

impl std::error::Error for PlanError {}

/// Parameters of the default straight-and-turning plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkParams {
    /// Initial double support, s (one rectangle covering both feet).
    pub initial_double_support: f64,
    /// Duration of each step (single support), s.
    pub step_duration: f64,
    /// Forward advance per step, m.
    pub step_length: f64,
    /// Lateral distance between the feet, m.
    pub step_width: f64,
    /// Foot length and width, m.
    pub foot_size: [f64; 2],
    /// Heading change per step, rad.
    pub turn_per_step: f64,
}

impl Default for WalkParams {
    /// The default scenario's walk: 1.0 s double support, 0.8 s steps of
    /// 0.20 m, width 0.20 m, foot 0.20 x 0.10 m, 0.1 rad per step.
    fn default() -> Self {
        WalkParams {
            initial_double_support: 1.0,
            step_duration: 0.8,
            step_length: 0.20,
            step_width: 0.20,
            foot_size: [0.20, 0.10],
            turn_per_step: 0.1,
        }
    }
}

/// A footstep plan: supports sorted by start time, the first at `t = 0`.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "json", derive(serde::Serialize, serde::Deserialize))]
pub struct FootstepPlan {
    supports: Vec<Support>,
}

impl FootstepPlan {
    /// A user-given plan, validated. Per support, in order: finite numbers
    /// and positive half sizes ([`PlanError::BadSupport`]), centre
    /// coordinates and half sizes within [`MAX_COORDINATE`]
    /// ([`PlanError::OutOfRange`]), then strictly increasing start times
    /// ([`PlanError::NotIncreasing`]).
    pub fn new(supports: Vec<Support>) -> Result<Self, PlanError> {
        let first = supports.first().ok_or(PlanError::Empty)?;
        if first.start != 0.0 {
            return Err(PlanError::FirstStart { start: first.start });
        }
        for (i, s) in supports.iter().enumerate() {
            let finite =
                s.center.iter().all(|x| x.is_finite()) && s.yaw.is_finite() && s.start.is_finite();
            if !(finite && s.half_size[0] > 0.0 && s.half_size[1] > 0.0) {
                return Err(PlanError::BadSupport { index: i });
            }
            if let Some(&value) = s
                .center
                .iter()
                .chain(&s.half_size)
                .find(|x| !(x.abs() <= MAX_COORDINATE))
            {
                return Err(PlanError::OutOfRange { index: i, value });
            }
            if i > 0 && !(s.start > supports[i - 1].start) {
                return Err(PlanError::NotIncreasing { index: i });
            }
        }
        Ok(FootstepPlan { supports })
    }

    /// A plan read from JSON: `{"supports": [{"center": [x, y], "yaw": r,
    /// "half_size": [hx, hy], "start": t}, ...]}` (feature `json`).
    #[cfg(feature = "json")]
    pub fn from_json(text: &str) -> Result<Self, String> {
        let raw: FootstepPlan = serde_json::from_str(text).map_err(|e| e.to_string())?;
        FootstepPlan::new(raw.supports).map_err(|e| e.to_string())
    }

    /// The default straight-and-turning walk, with supports covering at
    /// least `[0, until]`.
    ///
    /// Both feet start side by side at the origin, heading along `x`; the
    /// initial double support is one rectangle covering both feet. Then the
    /// left foot supports while the right one steps, and so on; each step
    /// turns the heading by `turn_per_step` and advances the path by
    /// `step_length` along the new heading.
    pub fn straight_turning(p: &WalkParams, until: f64) -> Self {
        let half_w = p.step_width / 2.0;
        let foot_half = [p.foot_size[0] / 2.0, p.foot_size[1] / 2.0];
        let mut supports = vec![Support {
            center: [0.0, 0.0],
            yaw: 0.0,
            half_size: [foot_half[0], half_w + foot_half[1]],
            start: 0.0,
        }];
        let mut path = [0.0f64, 0.0];
        let mut heading = 0.0f64;
        let mut side = 1.0f64; // left foot first
        let mut start = p.initial_double_support;
        let mut first = true;
        while start <= until {
            if !first {
                heading += p.turn_per_step;
                path[0] += p.step_length * heading.cos();
                path[1] += p.step_length * heading.sin();
            }
            first = false;
            let (s, c) = heading.sin_cos();
            supports.push(Support {
                center: [path[0] - s * side * half_w, path[1] + c * side * half_w],
                yaw: heading,
                half_size: foot_half,
                start,
            });
            side = -side;
            start += p.step_duration;
        }
        FootstepPlan { supports }
    }

    /// The supports, in order.
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }

    /// Index of the support active at time `t`.
    pub fn index_at(&self, t: f64) -> usize {
        // Start times are compared with a small tolerance so that a support
        // starting exactly at a sample instant is active at that sample.
        let eps = 1e-9;
        match self
            .supports
            .binary_search_by(|s| s.start.partial_cmp(&(t + eps)).expect("finite times"))
        {
            Ok(i) => i,
            Err(0) => 0,
            Err(i) => i - 1,
        }
    }

    /// The support active at time `t`.
    pub fn support_at(&self, t: f64) -> &Support {
        &self.supports[self.index_at(t)]
    }
}

/// A plan sampled at `t_j = j T`: for every sample, which support holds and
/// its two rows laid out flat (rows `2j`, `2j + 1`), with the inverse of
/// each sample's 2 x 2 row block. Built once per simulation; at tick `k` a
/// solver reads the window of samples `k + 1 ..= k + N` ([`Rows`]) in place.
#[derive(Debug, Clone)]
pub struct PlanTable {
    period: f64,
    samples: usize,
    /// The per-sample data, laid out so that a window is a set of slices.
    flat: FlatRows,
    rows: Vec<SupportRows>,
    supports: Vec<Support>,
}

/// The flat per-sample data of a [`PlanTable`].
#[derive(Debug, Clone)]
pub(crate) struct FlatRows {
    pub(crate) samples: usize,
    pub(crate) support_of_sample: Vec<usize>,
    pub(crate) dx: Vec<f64>,
    pub(crate) dy: Vec<f64>,
    pub(crate) lo: Vec<f64>,
    pub(crate) hi: Vec<f64>,
    /// Per sample `[i00, i01, i10, i11]`: `[z_x; z_y] = I [row 0; row 1]`.
    pub(crate) inv: Vec<[f64; 4]>,
    pub(crate) center: [Vec<f64>; 2],
    /// Per sample `j`, the first sample after `j` on another support (or
    /// `samples`): the support segments of a window in `O(segments)`.
    pub(crate) segment_end: Vec<usize>,
}

/// A window of constraint rows, `N` samples of a sampled plan, two rows per
/// sample (rows `2k`, `2k + 1` on sample `k`): the one shape in which every
/// solver reads a tick's rows, whether they lie in the shared
/// [`PlanTable`] or in a [`crate::horizon::Horizon`]'s own copy.
#[derive(Debug, Clone, Copy)]
pub struct Rows<'a> {
    /// Support index of each sample, `N`.
    pub support: &'a [usize],
    /// Row coefficient on `z_x`, `2N`.
    pub dx: &'a [f64],
    /// Row coefficient on `z_y`, `2N`.
    pub dy: &'a [f64],
    /// Lower bounds on the absolute row values `dx z_x + dy z_y`, `2N`.
    pub lo: &'a [f64],
    /// Upper bounds on the absolute row values, `2N`.
    pub hi: &'a [f64],
    /// Per sample `[i00, i01, i10, i11]`: `[z_x; z_y] = I [row 0; row 1]`.
    pub inv: &'a [[f64; 4]],
    /// Support centres (the ZMP reference and the cold start), per axis, `N`.
    pub center: [&'a [f64]; 2],
}

impl Rows<'_> {
    /// Number of samples `N`.
    pub fn samples(&self) -> usize {
        self.inv.len()
    }

    /// Largest violation of the rows by the ZMP trajectory `z` (absolute
    /// coordinates, metres; 0 when inside).
    pub fn violation(&self, z: [&[f64]; 2]) -> f64 {
        let mut v = 0.0f64;
        for r in 0..self.dx.len() {
            let k = r / 2;
            let val = self.dx[r] * z[0][k] + self.dy[r] * z[1][k];
            v = v.max(self.lo[r] - val).max(val - self.hi[r]);
        }
        v
    }

    /// Bounds of row `r` relative to the free response `z_free`: `(lo_r -
    /// f, hi_r - f)` with `f = dx_r z_free_x[k] + dy_r z_free_y[k]`, the bounds
    /// of the paper's LDP (row values `D (Z - Z_free)`).
    #[inline]
    pub fn bounds_relative_to(&self, zfree: [&[f64]; 2], r: usize) -> (f64, f64) {
        let k = r / 2;
        let free = self.dx[r] * zfree[0][k] + self.dy[r] * zfree[1][k];
        (self.lo[r] - free, self.hi[r] - free)
    }
}

impl FlatRows {
    /// The window of samples `first .. first + len`, if inside.
    #[inline]
    pub(crate) fn window(&self, first: usize, len: usize) -> Option<Rows<'_>> {
        let end = first.checked_add(len)?;
        if end > self.samples {
            return None;
        }
        let (r0, r1) = (2 * first, 2 * end);
        Some(Rows {
            support: &self.support_of_sample[first..end],
            dx: &self.dx[r0..r1],
            dy: &self.dy[r0..r1],
            lo: &self.lo[r0..r1],
            hi: &self.hi[r0..r1],
            inv: &self.inv[first..end],
            center: [&self.center[0][first..end], &self.center[1][first..end]],
        })
    }
}

impl PlanTable {
    /// Sample `plan` at period `period` for samples `0..samples`.
    pub fn new(plan: &FootstepPlan, period: f64, samples: usize) -> Self {
        let rows: Vec<SupportRows> = plan.supports().iter().map(Support::rows).collect();
        let support_of_sample: Vec<usize> = (0..samples)
            .map(|j| plan.index_at(j as f64 * period))
            .collect();
        let mut t = FlatRows {
            samples,
            dx: Vec::with_capacity(2 * samples),
            dy: Vec::with_capacity(2 * samples),
            lo: Vec::with_capacity(2 * samples),
            hi: Vec::with_capacity(2 * samples),
            inv: Vec::with_capacity(samples),
            center: [Vec::with_capacity(samples), Vec::with_capacity(samples)],
            segment_end: vec![samples; samples],
            support_of_sample,
        };
        for j in (0..samples.saturating_sub(1)).rev() {
            t.segment_end[j] = if t.support_of_sample[j + 1] == t.support_of_sample[j] {
                t.segment_end[j + 1]
            } else {
                j + 1
            };
        }
        for j in 0..samples {
            let r = rows[t.support_of_sample[j]];
            for a in 0..2 {
                t.dx.push(r.d[a][0]);
                t.dy.push(r.d[a][1]);
                t.lo.push(r.lo[a]);
                t.hi.push(r.hi[a]);
            }
            let det = r.d[0][0] * r.d[1][1] - r.d[0][1] * r.d[1][0];
            t.inv.push([
                r.d[1][1] / det,
                -r.d[0][1] / det,
                -r.d[1][0] / det,
                r.d[0][0] / det,
            ]);
            t.center[0].push(r.center[0]);
            t.center[1].push(r.center[1]);
        }
        PlanTable {
            period,
            samples,
            flat: t,
            rows,
            supports: plan.supports().to_vec(),
        }
    }

    /// The sample period.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Number of samples covered.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Index of the support at sample `j` (the last support beyond the table).
    #[inline]
    pub fn support_index(&self, j: usize) -> usize {
        match self.flat.support_of_sample.get(j) {
            Some(&s) => s,
            None => self.rows.len() - 1,
        }
    }

    /// The rows of the support at sample `j`.
    #[inline]
    pub fn rows_at(&self, j: usize) -> &SupportRows {
        &self.rows[self.support_index(j)]
    }

    /// The support at sample `j`.
    pub fn support_at_sample(&self, j: usize) -> &Support {
        &self.supports[self.support_index(j)]
    }

    /// All supports of the plan.
    pub fn supports(&self) -> &[Support] {
        &self.supports
    }

    /// The first sample after `j` (`j < samples`) on another support than
    /// `j`'s, or [`PlanTable::samples`] if none.
    #[inline]
    pub fn segment_end(&self, j: usize) -> usize {
        self.flat.segment_end[j]
    }

    /// The rows of samples `first .. first + len`, if inside the table.
    #[inline]
    pub fn window(&self, first: usize, len: usize) -> Option<Rows<'_>> {
        self.flat.window(first, len)
    }
}
