//! PNG plots of a run, drawn with plotters' bitmap backend.
//!
//! - [`plot_errors`]: the seed report's Figures 3 to 5, x, y and heading error
//!   (estimate − truth) over time since the first scan, with a zero line, the
//!   convergence time of [`crate::metrics`] and skipped scans marked. One 3-panel
//!   `errors.png` (1200 × 1050 px) and the three panels as `error_x.png`, `error_y.png`,
//!   `error_heading.png` (1200 × 400 px each).
//! - [`plot_trajectory`]: `trajectory.png`, 1200 px wide, the occupancy grid as an image
//!   in the map frame (free white, occupied black, unknown grey, outside the grid pale
//!   blue-grey), the truth and estimated paths, and particle-cloud snapshots as dots.
//!   Equal aspect ratio (one metre is as long in x as in y); cropped to the paths'
//!   bounding box plus a margin of 10 % of its larger side (at least 2 m).
//!
//! # The map image
//! Every pixel of the plotting area is coloured by the cell under its centre, found
//! through [`sextant::GridGeometry::map_to_cells`], so the origin's yaw is honoured. When
//! a pixel spans more than one cell, the grid is first pooled into blocks of
//! `⌈cells per pixel⌉²` cells, a block being occupied if any cell is (thin walls stay
//! visible), else free if any cell is, else unknown. The cost is one pass over the cells
//! and one over the pixels, so a 2000 × 2000 map renders in well under a second.
//!
//! Text uses DejaVu Sans from the `dejavu` crate, registered once as plotters'
//! `sans-serif`, so nothing depends on the fonts of the machine.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};
use sextant::{CellState, OccupancyGrid, Point2, Pose2, Stamp};

use crate::EvalError;
use crate::input::{EvalRow, ScanError};
use crate::metrics::{MetricsConfig, converged_after_s};

/// Width of every image, pixels.
pub const WIDTH_PX: u32 = 1200;
/// Height of one error panel, pixels.
const PANEL_HEIGHT_PX: u32 = 350;
/// The font family every text uses.
const FONT: &str = "sans-serif";

const TRUTH_COLOUR: RGBColor = RGBColor(0, 90, 220);
const ESTIMATE_COLOUR: RGBColor = RGBColor(220, 30, 30);
const ERROR_COLOUR: RGBColor = RGBColor(0, 90, 220);
const CONVERGED_COLOUR: RGBColor = RGBColor(0, 150, 60);
const SKIPPED_COLOUR: RGBColor = RGBColor(230, 120, 0);
const UNKNOWN_COLOUR: RGBColor = RGBColor(170, 170, 170);
const OUTSIDE_COLOUR: RGBColor = RGBColor(222, 226, 235);
/// Colours of successive particle snapshots.
const CLOUD_COLOURS: [RGBColor; 6] = [
    RGBColor(255, 140, 0),
    RGBColor(200, 0, 200),
    RGBColor(0, 170, 170),
    RGBColor(130, 60, 200),
    RGBColor(150, 100, 40),
    RGBColor(0, 160, 0),
];

/// The particle set at one moment, for [`plot_trajectory`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CloudSnapshot {
    /// When the snapshot was taken.
    pub stamp: Stamp,
    /// The particles' poses (`map_from_base`); only their positions are drawn.
    pub particles: Vec<Pose2>,
}

/// Registers the embedded font once; false if plotters rejected it.
fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| {
        register_font(FONT, FontStyle::Normal, dejavu::sans::regular()).is_ok()
            && register_font(FONT, FontStyle::Bold, dejavu::sans::bold()).is_ok()
    })
}

/// An [`EvalError::Plot`] for `path` from any plotting error.
fn plot_error(path: &Path) -> impl Fn(&dyn std::fmt::Display) -> EvalError + '_ {
    move |e| EvalError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// Fails unless the embedded font is registered.
fn require_font(path: &Path) -> Result<(), EvalError> {
    if font_ready() {
        Ok(())
    } else {
        Err(plot_error(path)(&"the embedded DejaVu font was rejected"))
    }
}

/// One panel of the error figure.
struct Panel {
    /// Title above the panel.
    title: &'static str,
    /// Y axis description, with unit.
    y_desc: &'static str,
    /// File of the panel on its own.
    file: &'static str,
    /// Which error component.
    value: fn(&ScanError) -> f64,
}

const PANELS: [Panel; 3] = [
    Panel {
        title: "x error (estimate − truth)",
        y_desc: "x error (m)",
        file: "error_x.png",
        value: |e| e.x_m,
    },
    Panel {
        title: "y error (estimate − truth)",
        y_desc: "y error (m)",
        file: "error_y.png",
        value: |e| e.y_m,
    },
    Panel {
        title: "heading error (estimate − truth, wrapped)",
        y_desc: "heading error (rad)",
        file: "error_heading.png",
        value: |e| e.yaw_rad,
    },
];

/// What the error panels show: per evaluated scan, seconds since the first scan, the
/// error and the skipped flag.
struct ErrorSeries {
    samples: Vec<(f64, ScanError, bool)>,
    converged_s: Option<f64>,
    t_range: Range<f64>,
}

impl ErrorSeries {
    fn new(rows: &[EvalRow]) -> Option<Self> {
        let first = rows.iter().map(|r| r.stamp).min()?;
        let mut samples: Vec<(f64, ScanError, bool)> = rows
            .iter()
            .filter_map(|r| r.error().map(|e| (r.stamp.secs_since(first), e, r.skipped)))
            .collect();
        if samples.is_empty() {
            return None;
        }
        samples.sort_by(|a, b| a.0.total_cmp(&b.0));
        let t_end = rows
            .iter()
            .map(|r| r.stamp.secs_since(first))
            .fold(0.0, f64::max);
        let t_range = 0.0..if t_end > 0.0 { t_end } else { 1.0 };
        let converged_s = converged_after_s(rows, &MetricsConfig::contract());
        Some(Self {
            samples,
            converged_s,
            t_range,
        })
    }
}

/// A value range that holds `values` and zero, padded by 5 % (±1 when it is empty or flat).
fn padded_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let span = hi - lo;
    if span < 1e-9 {
        return lo - 1.0..hi + 1.0;
    }
    lo - 0.05 * span..hi + 0.05 * span
}

/// Tick labels for an axis spanning `range`: about one decimal more than the tick step
/// (plotters puts about ten ticks on an axis), trailing zeros trimmed, no "-0".
fn tick_formatter(range: &Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let step = (range.end - range.start).abs() / 10.0;
    let decimals = if step > 0.0 && step.is_finite() {
        (-step.log10().floor() + 1.0).clamp(0.0, 9.0) as usize
    } else {
        3
    };
    move |v: &f64| {
        let text = format!("{v:.decimals$}");
        let text = if text.contains('.') {
            text.trim_end_matches('0').trim_end_matches('.')
        } else {
            &text
        };
        if text == "-0" {
            "0".to_string()
        } else {
            text.to_string()
        }
    }
}

/// The legend goes to the lower right when most of the last 40 % of the curve lies in
/// the upper half of the panel, else to the upper right.
fn panel_legend_position(
    points: &[(f64, f64)],
    t: &Range<f64>,
    y: &Range<f64>,
) -> SeriesLabelPosition {
    let t_cut = t.start + 0.6 * (t.end - t.start);
    let mid = 0.5 * (y.start + y.end);
    let (mut above, mut total) = (0usize, 0usize);
    for &(_, v) in points.iter().filter(|p| p.0 >= t_cut) {
        total += 1;
        above += usize::from(v > mid);
    }
    if 2 * above > total {
        SeriesLabelPosition::LowerRight
    } else {
        SeriesLabelPosition::UpperRight
    }
}

/// The corner of the view (a box of 40 % × 35 %) that the paths cross least.
fn trajectory_legend_position(
    truth: &[(f64, f64)],
    estimate: &[(f64, f64)],
    view: &View,
) -> SeriesLabelPosition {
    let (w, h) = (view.x.end - view.x.start, view.y.end - view.y.start);
    let (left, right) = (view.x.start + 0.4 * w, view.x.end - 0.4 * w);
    let (bottom, top) = (view.y.start + 0.35 * h, view.y.end - 0.35 * h);
    let count = |inside: &dyn Fn(f64, f64) -> bool| {
        truth
            .iter()
            .chain(estimate)
            .filter(|p| inside(p.0, p.1))
            .count()
    };
    let corners = [
        (
            SeriesLabelPosition::UpperRight,
            count(&|x, y| x > right && y > top),
        ),
        (
            SeriesLabelPosition::UpperLeft,
            count(&|x, y| x < left && y > top),
        ),
        (
            SeriesLabelPosition::LowerRight,
            count(&|x, y| x > right && y < bottom),
        ),
        (
            SeriesLabelPosition::LowerLeft,
            count(&|x, y| x < left && y < bottom),
        ),
    ];
    // The first corner with the fewest points: upper right on a tie.
    let fewest = corners.iter().map(|c| c.1).min().unwrap_or(0);
    corners
        .into_iter()
        .find(|c| c.1 == fewest)
        .map_or(SeriesLabelPosition::UpperRight, |c| c.0)
}

/// Draws one error panel on `area`.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    series: &ErrorSeries,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let points: Vec<(f64, f64)> = series
        .samples
        .iter()
        .map(|(t, e, _)| (*t, (panel.value)(e)))
        .filter(|(_, v)| v.is_finite())
        .collect();
    let y_range = padded_range(points.iter().map(|p| p.1));
    let t_range = series.t_range.clone();
    let x_labels = tick_formatter(&t_range);
    let y_labels = tick_formatter(&y_range);
    let legend_at = panel_legend_position(&points, &t_range, &y_range);
    let mut chart = ChartBuilder::on(area)
        .caption(panel.title, (FONT, 24))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(80)
        .build_cartesian_2d(t_range.clone(), y_range.clone())?;
    chart
        .configure_mesh()
        .x_desc("time since first scan (s)")
        .y_desc(panel.y_desc)
        .x_label_formatter(&x_labels)
        .y_label_formatter(&y_labels)
        .axis_desc_style((FONT, 18))
        .label_style((FONT, 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    chart
        .draw_series(LineSeries::new(
            [(t_range.start, 0.0), (t_range.end, 0.0)],
            BLACK.stroke_width(1),
        ))?
        .label("zero")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], BLACK.stroke_width(1)));
    chart
        .draw_series(LineSeries::new(points, ERROR_COLOUR.stroke_width(2)))?
        .label("estimate − truth")
        .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], ERROR_COLOUR.stroke_width(2)));
    let skipped: Vec<(f64, f64)> = series
        .samples
        .iter()
        .filter(|s| s.2)
        .map(|(t, e, _)| (*t, (panel.value)(e)))
        .filter(|(_, v)| v.is_finite())
        .collect();
    if !skipped.is_empty() {
        chart
            .draw_series(
                skipped
                    .into_iter()
                    .map(|p| Circle::new(p, 3, SKIPPED_COLOUR.filled())),
            )?
            .label("skipped scan (prediction only)")
            .legend(|(x, y)| Circle::new((x + 12, y), 3, SKIPPED_COLOUR.filled()));
    }
    if let Some(t) = series.converged_s {
        let style = CONVERGED_COLOUR.stroke_width(2);
        chart
            .draw_series(DashedLineSeries::new(
                [(t, y_range.start), (t, y_range.end)],
                8,
                6,
                style,
            ))?
            .label(format!("converged at {t:.2} s (< 0.3 m and < 10° for 5 s)"))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 24, y)], style));
    }
    chart
        .configure_series_labels()
        .position(legend_at)
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// Errors of drawing on a bitmap.
type BitmapError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Draws one PNG file with `draw` on its root area.
fn draw_png<F>(path: &Path, size: (u32, u32), draw: F) -> Result<(), EvalError>
where
    F: FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> Result<(), BitmapError>,
{
    require_font(path)?;
    let err = plot_error(path);
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    draw(&root).map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}

/// Writes the error plots into `out_dir` and returns their paths: `errors.png` (three
/// panels), then `error_x.png`, `error_y.png`, `error_heading.png`.
///
/// Only scans with a finite truth are drawn; [`EvalError::NothingToEvaluate`] when there
/// is none (an empty run included).
pub fn plot_errors(rows: &[EvalRow], out_dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let series =
        ErrorSeries::new(rows).ok_or(EvalError::NothingToEvaluate { scans: rows.len() })?;
    let mut written = Vec::with_capacity(1 + PANELS.len());
    let all = out_dir.join("errors.png");
    draw_png(&all, (WIDTH_PX, 3 * PANEL_HEIGHT_PX), |root| {
        let areas = root.split_evenly((PANELS.len(), 1));
        for (area, panel) in areas.iter().zip(&PANELS) {
            draw_panel(area, panel, &series)?;
        }
        Ok(())
    })?;
    written.push(all);
    for panel in &PANELS {
        let path = out_dir.join(panel.file);
        draw_png(&path, (WIDTH_PX, PANEL_HEIGHT_PX + 50), |root| {
            draw_panel(root, panel, &series)
        })?;
        written.push(path);
    }
    Ok(written)
}

/// The map-frame rectangle a trajectory plot shows: `x` and `y` ranges, metres.
#[derive(Debug, Clone, PartialEq)]
struct View {
    x: Range<f64>,
    y: Range<f64>,
}

impl View {
    /// The bounding box of `points` plus the margin; `None` without a finite point.
    fn around(points: impl Iterator<Item = Point2>) -> Option<Self> {
        let mut b: Option<(f64, f64, f64, f64)> = None;
        for p in points.filter(|p| p.x.is_finite() && p.y.is_finite()) {
            let (x0, x1, y0, y1) = b.unwrap_or((p.x, p.x, p.y, p.y));
            b = Some((x0.min(p.x), x1.max(p.x), y0.min(p.y), y1.max(p.y)));
        }
        let (x0, x1, y0, y1) = b?;
        let margin = (0.1 * (x1 - x0).max(y1 - y0)).max(2.0);
        Some(Self {
            x: x0 - margin..x1 + margin,
            y: y0 - margin..y1 + margin,
        })
    }

    /// Widens the shorter side about its centre so that the view has the aspect ratio of
    /// `width_px` × `height_px`; returns the metres per pixel.
    fn fit(&mut self, width_px: u32, height_px: u32) -> f64 {
        let (w, h) = (f64::from(width_px.max(1)), f64::from(height_px.max(1)));
        let m_per_px = ((self.x.end - self.x.start) / w).max((self.y.end - self.y.start) / h);
        let widen = |r: &Range<f64>, px: f64| {
            let c = 0.5 * (r.start + r.end);
            c - 0.5 * m_per_px * px..c + 0.5 * m_per_px * px
        };
        self.x = widen(&self.x, w);
        self.y = widen(&self.y, h);
        m_per_px
    }
}

/// The grid pooled into blocks of `factor` × `factor` cells (see the module doc).
struct Pooled {
    factor: usize,
    width: usize,
    height: usize,
    cells: Vec<CellState>,
}

impl Pooled {
    fn new(grid: &OccupancyGrid, factor: usize) -> Self {
        let g = grid.geometry();
        let factor = factor.max(1);
        if factor == 1 {
            return Self {
                factor,
                width: g.width(),
                height: g.height(),
                cells: grid.cells().to_vec(),
            };
        }
        let (width, height) = (g.width().div_ceil(factor), g.height().div_ceil(factor));
        // Rank: unknown 0 < free 1 < occupied 2; a block takes its highest rank.
        let mut rank = vec![0u8; width * height];
        for (i, c) in grid.cells().iter().enumerate() {
            let (col, row) = (i % g.width(), i / g.width());
            let r = match c {
                CellState::Unknown => 0,
                CellState::Free => 1,
                CellState::Occupied => 2,
            };
            let b = &mut rank[(row / factor) * width + col / factor];
            *b = (*b).max(r);
        }
        let cells = rank
            .into_iter()
            .map(|r| match r {
                2 => CellState::Occupied,
                1 => CellState::Free,
                _ => CellState::Unknown,
            })
            .collect();
        Self {
            factor,
            width,
            height,
            cells,
        }
    }

    /// The colour at a point in continuous cell units of the full grid.
    fn colour_at(&self, x_cells: f64, y_cells: f64) -> RGBColor {
        if !(x_cells >= 0.0 && y_cells >= 0.0) {
            return OUTSIDE_COLOUR;
        }
        let f = self.factor as f64;
        let (col, row) = ((x_cells / f) as usize, (y_cells / f) as usize);
        if col >= self.width || row >= self.height {
            return OUTSIDE_COLOUR;
        }
        match self.cells[row * self.width + col] {
            CellState::Free => WHITE,
            CellState::Occupied => BLACK,
            CellState::Unknown => UNKNOWN_COLOUR,
        }
    }
}

/// The map image of `view` at `width_px` × `height_px`, RGB bytes, row 0 at the top.
fn render_map(grid: &OccupancyGrid, view: &View, width_px: u32, height_px: u32) -> Vec<u8> {
    let g = grid.geometry();
    let m_per_px = (view.x.end - view.x.start) / f64::from(width_px.max(1));
    let cells_per_px = m_per_px / g.resolution_m();
    let factor = if cells_per_px > 1.0 {
        cells_per_px.ceil().min(1e6) as usize
    } else {
        1
    };
    let pooled = Pooled::new(grid, factor);
    // Pixel centres map to cell units affinely: origin plus column and row steps.
    let at = |i: f64, j: f64| {
        g.map_to_cells(Point2::new(
            view.x.start + (i + 0.5) * m_per_px,
            view.y.end - (j + 0.5) * m_per_px,
        ))
    };
    let (o, di, dj) = (at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0));
    let (ix, iy, jx, jy) = (di.x - o.x, di.y - o.y, dj.x - o.x, dj.y - o.y);
    let mut rgb = Vec::with_capacity(width_px as usize * height_px as usize * 3);
    for j in 0..height_px {
        let j = f64::from(j);
        let (x, y) = (o.x + j * jx, o.y + j * jy);
        for i in 0..width_px {
            let i = f64::from(i);
            let c = pooled.colour_at(x + i * ix, y + i * iy);
            rgb.extend_from_slice(&[c.0, c.1, c.2]);
        }
    }
    rgb
}

/// Writes `trajectory.png` to `path`: the map, the truth and estimated paths of `rows`
/// and the particle `clouds` (see the module doc). Times in the legend are seconds
/// since the first scan.
///
/// Without any finite pose in `rows` the view is the whole grid.
pub fn plot_trajectory(
    grid: &OccupancyGrid,
    rows: &[EvalRow],
    clouds: &[CloudSnapshot],
    path: &Path,
) -> Result<(), EvalError> {
    let mut order: Vec<&EvalRow> = rows.iter().collect();
    order.sort_by_key(|r| r.stamp);
    let truth: Vec<(f64, f64)> = order
        .iter()
        .filter_map(|r| r.usable_truth())
        .map(|p| (p.x, p.y))
        .collect();
    let estimate: Vec<(f64, f64)> = order
        .iter()
        .map(|r| r.estimate)
        .filter(|p| p.is_finite())
        .map(|p| (p.x, p.y))
        .collect();
    let g = grid.geometry();
    let corners = [
        (0.0, 0.0),
        (g.width() as f64, 0.0),
        (0.0, g.height() as f64),
        (g.width() as f64, g.height() as f64),
    ]
    .map(|(x, y)| g.cells_to_map(Point2::new(x, y)));
    let path_points = truth
        .iter()
        .chain(&estimate)
        .map(|&(x, y)| Point2::new(x, y));
    let mut view = View::around(path_points)
        .or_else(|| View::around(corners.into_iter()))
        .unwrap_or(View {
            x: 0.0..1.0,
            y: 0.0..1.0,
        });
    let first = order
        .first()
        .map(|r| r.stamp)
        .or_else(|| clouds.iter().map(|c| c.stamp).min())
        .unwrap_or_default();

    // Layout: title, then a chart whose plotting area gets the view's aspect ratio.
    const MARGIN: u32 = 12;
    const X_LABELS: u32 = 50;
    const Y_LABELS: u32 = 80;
    const TITLE: u32 = 44;
    let plot_w = WIDTH_PX - 2 * MARGIN - Y_LABELS;
    let aspect = (view.y.end - view.y.start) / (view.x.end - view.x.start);
    let plot_h = (f64::from(plot_w) * aspect).clamp(400.0, 1600.0).round() as u32;
    let height = plot_h + 2 * MARGIN + X_LABELS + TITLE;

    draw_png(path, (WIDTH_PX, height), |root| {
        let area = root
            .margin(8, 0, 0, 0)
            .titled("Trajectory in the map frame", (FONT, 26))?;
        let builder = || {
            let mut b = ChartBuilder::on(&area);
            b.margin(MARGIN)
                .x_label_area_size(X_LABELS)
                .y_label_area_size(Y_LABELS);
            b
        };
        // The plotting area's size does not depend on the ranges: measure it, then fit.
        let (pw, ph) = builder()
            .build_cartesian_2d(0.0..1.0, 0.0..1.0)?
            .plotting_area()
            .dim_in_pixel();
        view.fit(pw, ph);
        let mut chart = builder().build_cartesian_2d(view.x.clone(), view.y.clone())?;
        let (x_labels, y_labels) = (tick_formatter(&view.x), tick_formatter(&view.y));
        let map = BitMapElement::with_owned_buffer(
            (view.x.start, view.y.end),
            (pw, ph),
            render_map(grid, &view, pw, ph),
        );
        if let Some(map) = map {
            chart.draw_series(std::iter::once(map))?;
        }
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("x (m)")
            .y_desc("y (m)")
            .x_label_formatter(&x_labels)
            .y_label_formatter(&y_labels)
            .axis_desc_style((FONT, 18))
            .label_style((FONT, 15))
            .draw()?;
        let square = |c: RGBColor| {
            move |(x, y): (i32, i32)| {
                let corners = [(x + 4, y - 6), (x + 16, y + 6)];
                EmptyElement::at((0, 0))
                    + Rectangle::new(corners, c.filled())
                    + Rectangle::new(corners, BLACK.stroke_width(1))
            }
        };
        for (label, colour) in [
            ("free", WHITE),
            ("occupied", BLACK),
            ("unknown", UNKNOWN_COLOUR),
        ] {
            chart
                .draw_series(std::iter::empty::<Circle<(f64, f64), i32>>())?
                .label(label)
                .legend(square(colour));
        }
        for (k, cloud) in clouds.iter().enumerate() {
            let colour = CLOUD_COLOURS[k % CLOUD_COLOURS.len()];
            let dots = cloud
                .particles
                .iter()
                .filter(|p| p.is_finite())
                .map(|p| Circle::new((p.x, p.y), 1, colour.filled()));
            let t = cloud.stamp.secs_since(first);
            chart
                .draw_series(dots)?
                .label(format!("particles at {t:.1} s ({})", cloud.particles.len()))
                .legend(move |(x, y)| Circle::new((x + 10, y), 3, colour.filled()));
        }
        chart
            .draw_series(LineSeries::new(
                truth.iter().copied(),
                TRUTH_COLOUR.stroke_width(2),
            ))?
            .label("truth")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 24, y)], TRUTH_COLOUR.stroke_width(2)));
        chart
            .draw_series(LineSeries::new(
                estimate.iter().copied(),
                ESTIMATE_COLOUR.stroke_width(2),
            ))?
            .label("estimate")
            .legend(|(x, y)| {
                PathElement::new([(x, y), (x + 24, y)], ESTIMATE_COLOUR.stroke_width(2))
            });
        if let Some(&start) = truth.first().or(estimate.first()) {
            chart
                .draw_series(std::iter::once(Circle::new(
                    start,
                    6,
                    CONVERGED_COLOUR.filled(),
                )))?
                .label("start")
                .legend(|(x, y)| Circle::new((x + 10, y), 5, CONVERGED_COLOUR.filled()));
        }
        chart
            .configure_series_labels()
            .position(trajectory_legend_position(&truth, &estimate, &view))
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use sextant::{CellIndex, GridGeometry};
    use std::f64::consts::PI;

    /// Width and height of a PNG file, after checking its signature and size.
    fn png_size(path: &Path) -> (u32, u32) {
        let bytes = std::fs::read(path).unwrap();
        assert!(
            bytes.len() > 10_000,
            "{} is only {} bytes",
            path.display(),
            bytes.len()
        );
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let be =
            |i: usize| u32::from_be_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
        (be(16), be(20))
    }

    /// Copies plots to `$SEXTANT_EVAL_PLOT_DIR`, when set, to look at them.
    fn keep<'a>(paths: impl IntoIterator<Item = &'a PathBuf>) {
        if let Ok(dir) = std::env::var("SEXTANT_EVAL_PLOT_DIR") {
            for p in paths {
                std::fs::copy(p, Path::new(&dir).join(p.file_name().unwrap())).unwrap();
            }
        }
    }

    /// A 20 m × 12 m room at 0.05 m, walls on the border, an unknown block and a pillar,
    /// placed with yaw π as the MIT basement map is.
    fn room() -> OccupancyGrid {
        let g = GridGeometry::new(400, 240, 0.05, Pose2::new(20.0, 12.0, PI)).unwrap();
        OccupancyGrid::from_fn(g, |c: CellIndex| {
            if c.col < 2
                || c.row < 2
                || c.col >= 398
                || c.row >= 238
                || (180..200).contains(&c.col) && (100..140).contains(&c.row)
            {
                CellState::Occupied
            } else if c.col > 340 && c.row > 180 {
                CellState::Unknown
            } else {
                CellState::Free
            }
        })
    }

    /// A loop around the pillar, with an estimate that converges from a 1 m offset.
    fn loop_rows() -> Vec<EvalRow> {
        (0..400)
            .map(|i| {
                let t = i as f64 * 0.05;
                let a = t * 0.3;
                let truth = Pose2::new(10.0 + 6.0 * a.cos(), 6.0 + 3.5 * a.sin(), a + PI / 2.0);
                let k = (-t / 2.0).exp();
                let est = Pose2::new(
                    truth.x + k + 0.03 * (7.0 * t).sin(),
                    truth.y - 0.5 * k,
                    truth.theta + 0.3 * k,
                );
                let mut row = EvalRow::new(Stamp::from_secs_f64(t), est, Some(truth));
                row.update_ms = Some(2.0);
                row.skipped = i % 97 == 50;
                row
            })
            .collect()
    }

    #[test]
    fn plots_are_pngs_of_the_requested_width() {
        let dir = tempfile::tempdir().unwrap();
        let rows = loop_rows();
        let written = plot_errors(&rows, dir.path()).unwrap();
        let names: Vec<_> = written
            .iter()
            .map(|p| p.file_name().unwrap().to_str().unwrap().to_string())
            .collect();
        assert_eq!(
            names,
            [
                "errors.png",
                "error_x.png",
                "error_y.png",
                "error_heading.png"
            ]
        );
        assert_eq!(png_size(&written[0]), (WIDTH_PX, 3 * PANEL_HEIGHT_PX));
        for p in &written[1..] {
            assert_eq!(png_size(p).0, WIDTH_PX);
        }
        let clouds: Vec<CloudSnapshot> = [0usize, 100, 300]
            .iter()
            .map(|&i| CloudSnapshot {
                stamp: rows[i].stamp,
                particles: (0..300)
                    .map(|k| {
                        let e = rows[i].estimate;
                        let s = 1.0 / (1.0 + i as f64 / 50.0);
                        Pose2::new(
                            e.x + s * (k as f64 * 0.7).sin(),
                            e.y + s * (k as f64 * 1.3).cos(),
                            0.0,
                        )
                    })
                    .collect(),
            })
            .collect();
        let path = dir.path().join("trajectory.png");
        plot_trajectory(&room(), &rows, &clouds, &path).unwrap();
        assert_eq!(png_size(&path).0, WIDTH_PX);
        keep(written.iter().chain([&path]));
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let dir = tempfile::tempdir().unwrap();
        assert!(matches!(
            plot_errors(&[], dir.path()),
            Err(EvalError::NothingToEvaluate { scans: 0 })
        ));
        let no_truth = [EvalRow::new(Stamp(0), Pose2::IDENTITY, None)];
        assert!(plot_errors(&no_truth, dir.path()).is_err());
        // One scan, zero error: flat ranges.
        let one = [EvalRow::new(
            Stamp(5),
            Pose2::new(1.0, 1.0, 0.0),
            Some(Pose2::new(1.0, 1.0, 0.0)),
        )];
        assert_eq!(plot_errors(&one, dir.path()).unwrap().len(), 4);
        let path = dir.path().join("t.png");
        plot_trajectory(&room(), &[], &[], &path).unwrap();
        let nan = [EvalRow::new(Stamp(0), Pose2::new(f64::NAN, 0.0, 0.0), None)];
        plot_trajectory(&room(), &nan, &[CloudSnapshot::default()], &path).unwrap();
        plot_trajectory(&room(), &one, &[], &path).unwrap();
        assert!(plot_errors(&one, &dir.path().join("missing")).is_err());
    }

    #[test]
    fn view_fits_equal_aspect() {
        let mut v = View {
            x: 0.0..10.0,
            y: 0.0..2.0,
        };
        let m_per_px = v.fit(100, 50);
        assert!((m_per_px - 0.1).abs() < 1e-12);
        assert_eq!(v.x, 0.0..10.0);
        assert!((v.y.start + 1.5).abs() < 1e-12 && (v.y.end - 3.5).abs() < 1e-12);
        let around = View::around([Point2::new(1.0, 1.0)].into_iter()).unwrap();
        assert_eq!(
            around,
            View {
                x: -1.0..3.0,
                y: -1.0..3.0
            }
        );
        assert!(View::around([Point2::new(f64::NAN, 1.0)].into_iter()).is_none());
    }

    #[test]
    fn map_render_honours_yaw_and_pooling() {
        // 4 × 2 grid at 1 m, yaw π: cell (0, 0) covers map x in (9, 10], y in (4, 5].
        let g = GridGeometry::new(4, 2, 1.0, Pose2::new(10.0, 5.0, PI)).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            if c == (CellIndex { col: 0, row: 0 }) {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        // View 8..12 × 2..6 at 1 px per metre: pixel (i, j) centre is (8.5 + i, 5.5 − j).
        let view = View {
            x: 8.0..12.0,
            y: 2.0..6.0,
        };
        let rgb = render_map(&grid, &view, 4, 4);
        let px = |i: usize, j: usize| {
            [
                rgb[(j * 4 + i) * 3],
                rgb[(j * 4 + i) * 3 + 1],
                rgb[(j * 4 + i) * 3 + 2],
            ]
        };
        assert_eq!(px(1, 1), [0, 0, 0]); // (9.5, 4.5): the occupied cell
        assert_eq!(px(0, 1), [255, 255, 255]); // (8.5, 4.5): cell (1, 0)
        assert_eq!(
            px(2, 1),
            [OUTSIDE_COLOUR.0, OUTSIDE_COLOUR.1, OUTSIDE_COLOUR.2]
        ); // x > 10
        assert_eq!(
            px(1, 0),
            [OUTSIDE_COLOUR.0, OUTSIDE_COLOUR.1, OUTSIDE_COLOUR.2]
        ); // y > 5
        // At 2 m per pixel a one-cell wall still shows.
        let coarse = View {
            x: 2.0..10.0,
            y: 1.0..5.0,
        };
        let rgb = render_map(&grid, &coarse, 4, 2);
        assert!(rgb.chunks(3).any(|c| c == [0, 0, 0]));
    }

    #[test]
    fn large_map_renders_quickly() {
        let g = GridGeometry::new(2000, 2000, 0.05, Pose2::new(-50.0, -50.0, 0.3)).unwrap();
        let grid = OccupancyGrid::from_fn(g, |c| {
            if (c.col / 7 + c.row / 11) % 9 == 0 {
                CellState::Occupied
            } else {
                CellState::Free
            }
        });
        let rows: Vec<EvalRow> = (0..2000)
            .map(|i| {
                let a = i as f64 * 0.01;
                let p = Pose2::new(40.0 * a.cos(), 40.0 * a.sin(), a);
                EvalRow::new(Stamp::from_secs_f64(a), p, Some(p))
            })
            .collect();
        let dir = tempfile::tempdir().unwrap();
        let start = std::time::Instant::now();
        let path = dir.path().join("big.png");
        plot_trajectory(&grid, &rows, &[], &path).unwrap();
        let secs = start.elapsed().as_secs_f64();
        keep([&path]);
        // Generous bound for a loaded 2-core machine; typically a fraction of a second.
        assert!(secs < 10.0, "took {secs} s");
    }
}
